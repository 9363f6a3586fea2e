//! End-to-end tests of `study run`: results on stdout, one clear error line and exit
//! status 2 for bad input.

use assert_cmd::Command;
use predicates::prelude::*;
use std::io::Write;

fn study() -> Command {
    Command::cargo_bin("study").unwrap()
}

fn spec_file(text: &str) -> tempfile::NamedTempFile {
    let mut f = tempfile::Builder::new().suffix(".toml").tempfile().unwrap();
    f.write_all(text.as_bytes()).unwrap();
    f
}

const SHORT: &str = "[run]\nwarmup = 200.0\nduration = 100.0\n[observables]\ncollisions = {}\n";

#[test]
fn json_output_has_the_documented_keys() {
    let f = spec_file(SHORT);
    let out = study()
        .arg("run")
        .arg(f.path())
        .arg("--json")
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(v["schema_version"], 1);
    for key in [
        "events",
        "collisions",
        "floor_collisions",
        "simulated_time",
        "wall_time_s",
        "energy_initial",
        "energy_final",
        "remedy_tc",
        "remedy_velocity",
    ] {
        assert!(v["run"][key].is_number(), "run.{key} missing: {}", v["run"]);
    }
    assert_eq!(v["run"]["simulated_time"], 300.0);
    // The floor carries the bed: impulse per unit time ≈ total weight N m g = 102.
    let impulse = v["scalars"]["floor_impulse"]["value"].as_f64().unwrap();
    assert!((impulse - 102.0).abs() < 5.0, "{impulse}");
}

#[test]
fn human_output_names_the_counts() {
    let f = spec_file(SHORT);
    study().arg("run").arg(f.path()).assert().success().stdout(
        predicate::str::contains("collisions").and(predicate::str::contains("energy final")),
    );
}

#[test]
fn bad_input_is_one_line_naming_the_key_with_status_2() {
    for (text, key) in [
        ("[system]\nalpha_b = 1.5\n", "system.alpha_b"),
        ("[system]\nn_b = 900\n", "system.n_b"),
        ("[system]\ndiameter = -1.0\n", "system.diameter"),
        ("[system]\nn_btotal = 3\n", "system.n_btotal"),
        ("[system]\nn_b = \"many\"\n", "system.n_b"),
        ("[run]\nduration = 0.0\n", "run.duration"),
        ("[sytem]\nn_b = 3\n", "sytem"),
        ("[system\nn_b = 3\n", "malformed TOML"),
        (
            "[study]\nname = \"x\"\n[base.system]\nn_b = 3\n",
            "a study file: run it with `study submit`",
        ),
    ] {
        let f = spec_file(text);
        let out = study().arg("run").arg(f.path()).output().unwrap();
        assert_eq!(out.status.code(), Some(2), "{text}");
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(err.trim_end().lines().count(), 1, "{text}: {err}");
        assert!(err.contains(key), "{text}: {err}");
        assert!(err.contains(&f.path().display().to_string()), "{err}");
        assert!(out.stdout.is_empty());
    }
    let out = study()
        .args(["run", "/nonexistent/spec.toml"])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
}

#[test]
fn version_names_the_commit_and_the_build() {
    study()
        .arg("--version")
        .assert()
        .success()
        .stdout(predicate::str::contains("commit").and(predicate::str::contains("plain build")));
}
