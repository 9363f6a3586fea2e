//! End-to-end tests of the study orchestrator through the real `study` binary: submit,
//! status, query, resume after kill -9, retries of crashing workers, Ctrl-C and cancel,
//! extension, orphans, and every kind of bad input.

use assert_cmd::Command;
use std::path::{Path, PathBuf};
use std::process::Stdio;
use std::time::{Duration, Instant};

fn study() -> Command {
    Command::cargo_bin("study").unwrap()
}

fn bin() -> PathBuf {
    assert_cmd::cargo::cargo_bin("study")
}

/// A small study: 60 disks in a 10σ-wide box, a 2 × 2 grid, 2 replicas.
fn tiny(duration: f64) -> String {
    format!(
        r#"
[study]
name = "tiny"
replicas = 2
seed = 1

[base.system]
n_total = 60
width = 10.0

[base.run]
warmup = 20.0
duration = {duration}
checkpoint_every = 20.0

[base.observables]
profiles = {{ bin = 1.0 }}
collisions = {{}}
pair_correlation = {{ r_max = 2.0, dr = 0.1 }}
radial_temperature = {{ r_max = 2.0, dr = 0.2 }}
excess_mass = {{ r_max = 2.0 }}
snapshot = {{ every = 20.0 }}

[grid]
system.n_b = [5, 10]
system.alpha_b = [0.5, 0.8]
"#
    )
}

struct Dir {
    dir: tempfile::TempDir,
}

impl Dir {
    fn new() -> Dir {
        Dir {
            dir: tempfile::tempdir().unwrap(),
        }
    }
    fn path(&self, name: &str) -> PathBuf {
        self.dir.path().join(name)
    }
    fn write(&self, name: &str, text: &str) -> PathBuf {
        let p = self.path(name);
        std::fs::write(&p, text).unwrap();
        p
    }
}

/// `study ARGS --db DB`, run to its end.
fn on(db: &Path, args: &[&str]) -> std::process::Output {
    study().args(args).arg("--db").arg(db).output().unwrap()
}

/// Migration 0010 on `copy`, a database of 4 points × 2 replicas in which the second replica
/// of the first point warned. One replica of the second point is marked as warned too, and
/// each warned replica's δ is set so that its pair's z is known: the warned points' δ errors
/// must be the runs' combined error times the rms of those z (pooled, not the largest nor a
/// point's own), every other point's unscaled; and with z below 1, unscaled everywhere.
/// Fig. 4 reads the scaled error, and its Z_A error carries Z_A's own factor.
fn point_error_is_scaled_where_a_run_warned(copy: &Path) {
    let conn = rusqlite::Connection::open(copy).unwrap();
    conn.execute(
        "UPDATE runs SET warnings = 1 WHERE id = (SELECT id FROM runs WHERE n_b > 0 \
         AND warnings = 0 ORDER BY point, replica LIMIT 1 OFFSET 1)",
        [],
    )
    .unwrap();
    // Each point's replicas (run id, value, error, warned), in point and replica order.
    let pairs = |name: &str| -> Vec<[(String, f64, f64, bool); 2]> {
        let mut st = conn
            .prepare(
                "SELECT r.id, s.value, s.error, r.warnings > 0 FROM scalars s \
                 JOIN runs r ON r.id = s.run_id WHERE s.name = ?1 ORDER BY r.point, r.replica",
            )
            .unwrap();
        let rows: Vec<(String, f64, f64, bool)> = st
            .query_map([name], |r| Ok((r.get(0)?, r.get(1)?, r.get(2)?, r.get(3)?)))
            .unwrap()
            .map(Result::unwrap)
            .collect();
        rows.chunks(2)
            .map(|p| [p[0].clone(), p[1].clone()])
            .collect()
    };
    let combined = |p: &[(String, f64, f64, bool); 2]| p[0].2.hypot(p[1].2) / 2.0;
    for zs in [[3.0, 1.5], [0.5, 0.3]] {
        // Set the warned replica's δ at z from its partner.
        let mut k = 0;
        for p in pairs("delta") {
            let Some(w) = p.iter().position(|r| r.3) else {
                continue;
            };
            let (warned, other) = (&p[w], &p[1 - w]);
            let value = other.1 + zs[k] * warned.2.hypot(other.2);
            conn.execute(
                "UPDATE scalars SET value = ?1 WHERE name = 'delta' AND run_id = ?2",
                rusqlite::params![value, warned.0],
            )
            .unwrap();
            k += 1;
        }
        assert_eq!(k, 2, "two warned points");
        let scale = ((zs[0] * zs[0] + zs[1] * zs[1]) / 2.0).sqrt().max(1.0);
        let got = query(
            copy,
            "SELECT error, error_runs, error_scale, warned FROM point_scalars \
             WHERE study = 'tiny' AND name = 'delta' ORDER BY point",
        );
        let rows: Vec<Vec<f64>> = got
            .lines()
            .skip(1)
            .map(|l| l.split(',').map(|f| f.parse().unwrap()).collect())
            .collect();
        assert_eq!(rows.len(), 4, "{got}");
        let close = |a: f64, b: f64| (a - b).abs() <= 1e-9 * b;
        for (row, p) in rows.iter().zip(pairs("delta")) {
            let warned = p.iter().filter(|r| r.3).count();
            let want = if warned > 0 { scale } else { 1.0 };
            assert!(close(row[1], combined(&p)), "z {zs:?}: error_runs {got}");
            assert!(close(row[2], want), "z {zs:?}: error_scale {want} {got}");
            assert!(close(row[0], combined(&p) * want), "z {zs:?}: error {got}");
            assert_eq!(row[3], warned as f64, "z {zs:?}: warned {got}");
        }
        // Fig. 4 reads them: δ's scaled error, and Z_A's with Z_A's own factor, by hand.
        let z_a = pairs("z_a");
        let z2: Vec<f64> = z_a
            .iter()
            .filter(|p| p[0].3 || p[1].3)
            .map(|p| (p[0].1 - p[1].1).powi(2) / (p[0].2.powi(2) + p[1].2.powi(2)))
            .collect();
        let z_a_scale = (z2.iter().sum::<f64>() / z2.len() as f64).sqrt().max(1.0);
        let fig4 = query(
            copy,
            "SELECT delta_err, z_a_err FROM fig4_segregation WHERE study = 'tiny' ORDER BY point",
        );
        for ((line, row), p) in fig4.lines().skip(1).zip(&rows).zip(&z_a) {
            let (d, z) = line.split_once(',').unwrap();
            let (d, z): (f64, f64) = (d.parse().unwrap(), z.parse().unwrap());
            let f = if p[0].3 || p[1].3 { z_a_scale } else { 1.0 };
            assert!(close(d, row[0]), "{fig4}");
            assert!(close(z, combined(p) * f), "{fig4}: z_a factor {f}");
        }
    }
}

/// Migration 0010's profiles on `copy` (after [`point_error_is_scaled_where_a_run_warned`]:
/// one replica warned at each of two points). The warned run's n_A profile is moved by 5
/// errors in every bin, so that n_A's rms z over the warned points' bins is above 1. For every
/// quantity, by hand from the profiles: the rms z of the warned points' bins pooled over all
/// points, and each bin's combined error, times that factor (when above 1) at a warned point;
/// the error columns of Figs. 1–3 must be those.
fn profile_error_is_scaled_where_a_run_warned(copy: &Path) {
    rusqlite::Connection::open(copy)
        .unwrap()
        .execute(
            "UPDATE profiles SET density_a = density_a + 5 * density_a_err \
             WHERE run_id = (SELECT id FROM runs WHERE warnings > 0 ORDER BY point LIMIT 1)",
            [],
        )
        .unwrap();
    // A NULL is an empty CSV field, written `""`.
    let opt = |s: &str| (!s.is_empty() && s != "\"\"").then(|| s.parse::<f64>().unwrap());
    for (column, view, filter) in [
        ("density_a", "fig1_density", "r.n_b > 0"),
        ("density_b", "fig1_density", "r.n_b > 0"),
        ("temperature_a", "fig2_temperature", "1"),
        ("temperature_b", "fig2_temperature", "1"),
        ("ratio", "fig3_temperature_ratio", "p.ratio IS NOT NULL"),
    ] {
        // Every run's bins: point, z, value, error, whether any replica of the point warned.
        let bins = query(
            copy,
            &format!(
                "SELECT r.point, p.z, p.{column}, p.{column}_err, \
                 (SELECT max(o.warnings > 0) FROM runs o WHERE o.point = r.point), \
                 {filter} FROM profiles p JOIN runs r ON r.id = p.run_id \
                 ORDER BY r.point, p.z, r.replica"
            ),
        );
        let rows: Vec<Vec<String>> = bins
            .lines()
            .skip(1)
            .map(|l| l.split(',').map(str::to_string).collect())
            .collect();
        let mut z2 = Vec::new();
        let mut expected = Vec::new();
        // One bin of one point: both replicas' rows, or one where the other's profile ends.
        for bin in rows.chunk_by(|a, b| a[0] == b[0] && a[1] == b[1]) {
            let warned = bin[0][4] == "1";
            let known: Vec<(f64, f64)> = bin
                .iter()
                .filter_map(|r| Some((opt(&r[2])?, opt(&r[3])?)))
                .collect();
            if let [(v1, e1), (v2, e2)] = known[..]
                && warned
                && e1 > 0.0
                && e2 > 0.0
            {
                z2.push((v1 - v2).powi(2) / (e1 * e1 + e2 * e2));
            }
            if bin.iter().any(|r| r[5] == "1") {
                let combined = (!known.is_empty()).then(|| {
                    known.iter().map(|(_, e)| e * e).sum::<f64>().sqrt() / known.len() as f64
                });
                expected.push((combined, warned));
            }
        }
        let scale = (z2.iter().sum::<f64>() / z2.len() as f64).sqrt();
        if column == "density_a" {
            assert!(
                scale > 1.0,
                "n_A's warned rms z {scale} must exceed 1 to bite"
            );
        }
        let got: Vec<Option<f64>> = query(
            copy,
            &format!("SELECT {column}_err FROM {view} WHERE study = 'tiny' ORDER BY point, z"),
        )
        .lines()
        .skip(1)
        .map(opt)
        .collect();
        assert_eq!(got.len(), expected.len(), "{column}");
        assert!(expected.iter().any(|e| e.1) && expected.iter().any(|e| !e.1));
        for (g, (runs, warned)) in got.iter().zip(&expected) {
            let want = runs.map(|r| if *warned { r * scale.max(1.0) } else { r });
            match (g, want) {
                (Some(g), Some(w)) => {
                    assert!(
                        (g - w).abs() <= 1e-9 * w,
                        "{column}: {g} against {w} ({warned})"
                    )
                }
                (g, w) => assert_eq!(*g, w, "{column}"),
            }
        }
    }
}

fn query(db: &Path, sql: &str) -> String {
    let out = study()
        .args(["query", "--csv", "--db"])
        .arg(db)
        .arg(sql)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8(out.stdout).unwrap()
}

/// The results that must not depend on how a sweep was run.
fn results(db: &Path) -> String {
    query(
        db,
        "SELECT s.run_id, s.name, s.value, s.error FROM scalars s ORDER BY s.run_id, s.name",
    )
}

fn submit(dir: &Dir, file: &Path, db: &Path) -> std::process::Output {
    study()
        .current_dir(dir.dir.path())
        .args(["submit", "--workers", "2", "--db"])
        .arg(db)
        .arg(file)
        .output()
        .unwrap()
}

/// `study submit --dry-run`: what a submit would do, without running or recording anything.
fn dry_run(file: &Path, db: &Path) -> std::process::Output {
    study()
        .args(["submit", "--dry-run", "--db"])
        .arg(db)
        .arg(file)
        .output()
        .unwrap()
}

#[test]
fn submit_then_status_then_query() {
    let d = Dir::new();
    let file = d.write("tiny.toml", &tiny(40.0));
    let db = d.path("s.db");
    let out = submit(&d, &file, &db);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let status = study().args(["status", "--db"]).arg(&db).output().unwrap();
    let text = String::from_utf8(status.stdout).unwrap();
    assert!(text.contains("tiny: 8 runs: 8 done"), "{text}");
    let json = study()
        .args(["status", "--json", "--db"])
        .arg(&db)
        .output()
        .unwrap();
    let v: serde_json::Value = serde_json::from_slice(&json.stdout).unwrap();
    assert_eq!(v["schema_version"], 1);
    assert_eq!(v["studies"][0]["counts"]["done"], 8);
    assert_eq!(v["studies"][0]["progress"], 1.0);
    // The figure view has one row per point, with both replicas averaged.
    let fig4 = query(
        &db,
        "SELECT n_b, alpha_b, replicas, delta IS NOT NULL FROM fig4_segregation ORDER BY 1, 2",
    );
    assert_eq!(
        fig4,
        "n_b,alpha_b,replicas,delta IS NOT NULL\n5,0.5,2,1\n5,0.8,2,1\n10,0.5,2,1\n10,0.8,2,1\n"
    );
    // The replicas' consistency: z of δ's two replicas at each point, by hand.
    let by_hand = query(
        &db,
        "SELECT s.value, s.error FROM scalars s JOIN runs r ON r.id = s.run_id \
         WHERE s.name = 'delta' ORDER BY r.point, r.replica",
    );
    let v: Vec<(f64, f64)> = by_hand
        .lines()
        .skip(1)
        .map(|l| {
            let (a, b) = l.split_once(',').unwrap();
            (a.parse().unwrap(), b.parse().unwrap())
        })
        .collect();
    let z2: Vec<f64> = v
        .chunks(2)
        .map(|p| (p[0].0 - p[1].0).powi(2) / (p[0].1.powi(2) + p[1].1.powi(2)))
        .collect();
    let rms_z = (z2.iter().sum::<f64>() / z2.len() as f64).sqrt();
    let view = query(
        &db,
        "SELECT pairs, rms_z FROM replica_consistency WHERE study = 'tiny' AND name = 'delta'",
    );
    let (pairs, got) = view.lines().nth(1).unwrap().split_once(',').unwrap();
    assert_eq!(pairs, "4");
    let got: f64 = got.parse().unwrap();
    assert!(
        (got - rms_z).abs() <= 1e-12 * rms_z,
        "{got} against {rms_z}"
    );
    // Split by whether a run warned, every pair is in one of the two rows.
    let split = query(
        &db,
        "SELECT sum(pairs), sum(pairs * rms_z * rms_z) FROM replica_consistency_by_warnings \
         WHERE study = 'tiny' AND name = 'delta'",
    );
    let (pairs, sum_z2) = split.lines().nth(1).unwrap().split_once(',').unwrap();
    assert_eq!(pairs, "4");
    let sum_z2: f64 = sum_z2.parse().unwrap();
    assert!(
        (sum_z2 - 4.0 * rms_z * rms_z).abs() <= 1e-9 * rms_z * rms_z,
        "{sum_z2} against {}",
        4.0 * rms_z * rms_z
    );
    // A copy in which the second replica of the first point warned: that pair alone is in
    // the warned row (either run of a pair warning puts it there), the other three not.
    let copy = d.path("warned.db");
    rusqlite::Connection::open(&db)
        .unwrap()
        .execute("VACUUM INTO ?1", [copy.to_str().unwrap()])
        .unwrap();
    rusqlite::Connection::open(&copy)
        .unwrap()
        .execute(
            "UPDATE runs SET warnings = 1 WHERE id = (SELECT id FROM runs \
             WHERE id IN (SELECT run_id FROM scalars WHERE name = 'delta') \
             ORDER BY point, replica LIMIT 1 OFFSET 1)",
            [],
        )
        .unwrap();
    let split = query(
        &copy,
        "SELECT warned, pairs, rms_z FROM replica_consistency_by_warnings \
         WHERE study = 'tiny' AND name = 'delta' ORDER BY warned",
    );
    let rows: Vec<(String, String, f64)> = split
        .lines()
        .skip(1)
        .map(|l| {
            let f: Vec<&str> = l.split(',').collect();
            (f[0].to_string(), f[1].to_string(), f[2].parse().unwrap())
        })
        .collect();
    let quiet = (z2[1..].iter().sum::<f64>() / 3.0).sqrt();
    assert_eq!(
        (rows[0].0.as_str(), rows[0].1.as_str()),
        ("0", "3"),
        "{split}"
    );
    assert_eq!(
        (rows[1].0.as_str(), rows[1].1.as_str()),
        ("1", "1"),
        "{split}"
    );
    assert!((rows[0].2 - quiet).abs() <= 1e-9 * quiet, "{split}");
    assert!(
        (rows[1].2 - z2[0].sqrt()).abs() <= 1e-9 * z2[0].sqrt(),
        "{split}"
    );
    point_error_is_scaled_where_a_run_warned(&copy);
    profile_error_is_scaled_where_a_run_warned(&copy);
    // Every observable table is filled, and every figure view answers.
    for table in [
        "profiles",
        "pair_slabs",
        "pair_correlation",
        "radial_temperature",
        "snapshots",
    ] {
        let n = query(&db, &format!("SELECT count(DISTINCT run_id) FROM {table}"));
        assert_eq!(n.lines().nth(1), Some("8"), "{table}");
    }
    for view in [
        "fig1_density",
        "fig2_temperature",
        "fig3_temperature_ratio",
        "fig4_segregation",
        "fig5_mass_ratio",
        "fig6_snapshot",
        "fig7_pair_correlation",
        "fig8_contact_ratio",
        "fig9_radial_temperature",
    ] {
        let n = query(&db, &format!("SELECT count(*) FROM {view}"));
        let rows: i64 = n.lines().nth(1).unwrap().parse().unwrap();
        assert!(rows > 0, "{view} is empty");
    }
    // Provenance is recorded.
    let prov = query(
        &db,
        "SELECT count(*) FROM runs WHERE engine_version IS NOT NULL AND git_commit IS NOT NULL AND wall_s > 0 AND events > 0",
    );
    assert_eq!(prov, "count(*)\n8\n");
    // The commit and build are the ones the binary that ran the workers names.
    let version = study().arg("--version").output().unwrap();
    let version = String::from_utf8(version.stdout).unwrap();
    let (commit, build) = version
        .trim()
        .split_once("(commit ")
        .and_then(|(_, rest)| rest.strip_suffix(')')?.split_once(", "))
        .unwrap_or_else(|| panic!("unexpected --version: {version}"));
    assert_eq!(
        query(&db, "SELECT DISTINCT git_commit, build FROM runs"),
        format!("git_commit,build\n{commit},{build}\n")
    );
    // Aligned table output, and writes refused.
    let table = study()
        .args(["query", "--db"])
        .arg(&db)
        .arg("SELECT state, count(*) AS n FROM runs GROUP BY state")
        .output()
        .unwrap();
    assert_eq!(
        String::from_utf8(table.stdout).unwrap(),
        "state  n\n-----  -\ndone   8\n"
    );
    for write in ["DELETE FROM runs", "attach 'other.db' AS other"] {
        let refused = study()
            .args(["query", "--db"])
            .arg(&db)
            .arg(write)
            .output()
            .unwrap();
        assert_eq!(refused.status.code(), Some(2), "{write}");
        assert!(
            String::from_utf8_lossy(&refused.stderr).contains("would write (refused)"),
            "{write}"
        );
    }
    assert_eq!(query(&db, "SELECT count(*) FROM runs"), "count(*)\n8\n");
    // Re-submitting runs nothing again.
    let again = submit(&d, &file, &db);
    assert!(String::from_utf8_lossy(&again.stderr).contains("0 new, 0 to extend, 8 unchanged"));
    // Export writes the tables.
    study()
        .args(["export", "tiny", "--csv"])
        .arg(d.path("out"))
        .arg("--db")
        .arg(&db)
        .assert()
        .success();
    let scalars = std::fs::read_to_string(d.path("out/scalars.csv")).unwrap();
    assert!(scalars.lines().count() > 8 * 10);
    // Values bind to ?1, ?2, … (the claims' queries take the study as ?1).
    let sql = "SELECT count(*) FROM study_runs WHERE study = ?1 AND active = ?2";
    let bound = on(&db, &["query", "--csv", sql, "tiny", "1"]);
    assert_eq!(String::from_utf8(bound.stdout).unwrap(), "count(*)\n8\n");
    // The export's seeds are the unsigned numbers a spec takes; the table holds their bits.
    let runs = std::fs::read_to_string(d.path("out/runs.csv")).unwrap();
    let mut exported: Vec<u64> = runs
        .lines()
        .skip(1)
        .map(|l| l.split(',').nth(3).unwrap().parse().unwrap())
        .collect();
    let mut stored: Vec<u64> = query(&db, "SELECT seed FROM runs")
        .lines()
        .skip(1)
        .map(|l| l.parse::<i64>().unwrap() as u64)
        .collect();
    exported.sort_unstable();
    stored.sort_unstable();
    assert_eq!(exported, stored);
    // A cell wider than a format width may be (65 535) is printed whole.
    let wide_sql = "SELECT replace(hex(zeroblob(40000)), '00', 'xy') AS wide";
    let wide = on(&db, &["query", wide_sql]);
    assert!(
        wide.status.success(),
        "{}",
        String::from_utf8_lossy(&wide.stderr)
    );
    assert_eq!(wide.stdout.len(), "wide\n".len() + 2 * 80_001);
    // A reader that stops early (`| head`) ends the query quietly, without a panic.
    let mut child = std::process::Command::new(bin())
        .args(["query", "--db"])
        .arg(&db)
        .arg(wide_sql)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    drop(child.stdout.take());
    let closed = child.wait_with_output().unwrap();
    let stderr = String::from_utf8_lossy(&closed.stderr);
    assert!(!stderr.contains("panicked"), "{stderr}");
    #[cfg(unix)]
    {
        use std::os::unix::process::ExitStatusExt;
        assert_eq!(closed.status.signal(), Some(libc::SIGPIPE), "{stderr}");
    }
    // The claims of a study that holds none of the paper's points decide nothing; an
    // unknown study is an error.
    let claims = on(&db, &["claims", "tiny"]);
    assert!(claims.status.success());
    let claims = String::from_utf8(claims.stdout).unwrap();
    assert!(
        !claims.contains("agree: yes") && !claims.contains("agree: no"),
        "{claims}"
    );
    let unknown = on(&db, &["claims", "tinny"]);
    assert_eq!(unknown.status.code(), Some(2));
    assert!(
        String::from_utf8_lossy(&unknown.stderr).contains("no study named `tinny` (it holds tiny)")
    );
    // Without a name: `paper`, which this database lacks.
    let default = on(&db, &["claims"]);
    assert_eq!(default.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&default.stderr).contains("no study named `paper`"));
}

/// `study claims` without a name falls back to `smoke`, the README's first command's study,
/// when the database has no `paper` (as `study plot` does).
#[test]
fn claims_fall_back_to_the_smoke_study() {
    let d = Dir::new();
    let db = d.path("s.db");
    let smoke = tiny(20.0).replace("name = \"tiny\"", "name = \"smoke\"");
    assert!(
        submit(&d, &d.write("smoke.toml", &smoke), &db)
            .status
            .success()
    );
    let out = on(&db, &["claims"]);
    assert!(out.status.success());
    assert!(
        String::from_utf8_lossy(&out.stderr).contains("judged on `smoke`"),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
}

/// A run the engine stops (here an inelastic collapse on a static floor, caught by the
/// watchdog within ~10 time units) fails at its first attempt: the same spec would fail the
/// same way again, where a crashed worker's run is retried (test above).
#[test]
fn a_run_whose_spec_fails_is_not_retried() {
    let d = Dir::new();
    let file = d.write(
        "collapse.toml",
        "[study]\nname = \"collapse\"\nseed = 1\n\
         [base.system]\nn_total = 60\nn_b = 10\nwidth = 10.0\nalpha_a = 0.5\nalpha_b = 0.5\n\
         [base.floor]\nwaveform = \"static\"\n[base.collapse]\nmax_event_rate = 1e4\n\
         [base.run]\nwarmup = 20.0\nduration = 1000.0\n\
         [grid]\nsystem.alpha_b = [0.5, 0.6]\n",
    );
    let db = d.path("c.db");
    let out = submit(&d, &file, &db);
    assert_eq!(out.status.code(), Some(1));
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        stderr.contains("(not retried: the spec itself fails)")
            && stderr.contains("inelastic collapse"),
        "{stderr}"
    );
    assert_eq!(
        query(
            &db,
            "SELECT state, attempts, count(*) FROM runs GROUP BY 1, 2"
        ),
        "state,attempts,count(*)\nfailed,1,2\n"
    );
}

/// Commands given a database that does not exist (a mistyped --db) say so and create
/// nothing: no empty database, no figure directory.
#[test]
fn commands_on_a_missing_database_create_nothing() {
    let d = Dir::new();
    for args in [
        &["plot", "all"][..],
        &["retry", "tiny"],
        &["cancel", "tiny"],
        &["status"],
        &["query", "SELECT 1"],
        &["claims"],
        &["export", "tiny", "--csv", "out"],
        &["resume", "tiny"],
    ] {
        let out = study()
            .current_dir(d.dir.path())
            .args(args)
            .args(["--db", "typo.db"])
            .output()
            .unwrap();
        assert_eq!(out.status.code(), Some(2), "{args:?}");
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert!(
            stderr.contains("typo.db: no such database"),
            "{args:?}: {stderr}"
        );
        let left: Vec<_> = std::fs::read_dir(d.dir.path()).unwrap().collect();
        assert!(left.is_empty(), "{args:?} left {left:?}");
    }
}

#[test]
fn kill_9_then_resume_gives_the_results_of_an_uninterrupted_sweep() {
    let d = Dir::new();
    let file = d.write("tiny.toml", &tiny(1500.0));
    let reference = d.path("reference.db");
    assert!(submit(&d, &file, &reference).status.success());

    let db = d.path("killed.db");
    let mut child = std::process::Command::new(bin())
        .current_dir(d.dir.path())
        .args(["submit", "--workers", "2", "-q", "--db"])
        .arg(&db)
        .arg(&file)
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    // Kill it once some runs are done and others are under way.
    let start = Instant::now();
    loop {
        std::thread::sleep(Duration::from_millis(100));
        if db.exists() {
            let out = study()
                .args(["query", "--csv", "--db"])
                .arg(&db)
                .arg("SELECT count(*) FROM runs WHERE state = 'done'")
                .output()
                .unwrap();
            let n: i64 = String::from_utf8_lossy(&out.stdout)
                .lines()
                .nth(1)
                .and_then(|l| l.parse().ok())
                .unwrap_or(0);
            if n >= 2 {
                break;
            }
        }
        assert!(
            start.elapsed() < Duration::from_secs(120),
            "the sweep made no progress"
        );
    }
    child.kill().unwrap(); // SIGKILL
    child.wait().unwrap();
    let mid = query(
        &db,
        "SELECT state, count(*) FROM runs GROUP BY state ORDER BY state",
    );
    assert!(mid.contains("running") || mid.contains("pending"), "{mid}");
    // Status tells the runs of the dead sweep apart, and gives no time to the end.
    let text = String::from_utf8(on(&db, &["status"]).stdout).unwrap();
    assert!(!text.contains("eta"), "{text}");
    let running = query(&db, "SELECT count(*) FROM runs WHERE state = 'running'");
    let running: i64 = running.lines().nth(1).unwrap().parse().unwrap();
    assert_eq!(
        text.contains(&format!(
            "  {running} of the running runs have lost their sweep (was it killed?)"
        )),
        running > 0,
        "{running} running: {text}"
    );
    let out = submit(&d, &file, &db);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert_eq!(results(&db), results(&reference));
    assert_eq!(
        query(&db, "SELECT count(*) FROM runs WHERE state = 'done'"),
        "count(*)\n8\n"
    );
    // Nothing was stored twice.
    assert_eq!(
        query(
            &db,
            "SELECT count(*) FROM (SELECT run_id, name FROM scalars GROUP BY run_id, name HAVING count(*) > 1)"
        ),
        "count(*)\n0\n"
    );
}

#[test]
fn a_crashing_worker_is_retried_and_a_hopeless_one_fails_with_its_error() {
    let d = Dir::new();
    let file = d.write("tiny.toml", &tiny(40.0));
    let db = d.path("s.db");
    // Every run's first attempt crashes; the second succeeds.
    let out = study()
        .env("STUDY_FAULT_INJECT", "crash:1")
        .args(["submit", "-w", "2", "--db"])
        .arg(&db)
        .arg(&file)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert_eq!(
        query(
            &db,
            "SELECT attempts, state, count(*) FROM runs GROUP BY 1, 2"
        ),
        "attempts,state,count(*)\n2,done,8\n"
    );
    assert_eq!(
        query(
            &db,
            "SELECT outcome, count(*) FROM attempts GROUP BY outcome ORDER BY outcome"
        ),
        "outcome,count(*)\ndone,8\nfailed,8\n"
    );
    // Always crashing: failed after 3 attempts, the sweep goes on, status says why.
    let db2 = d.path("t.db");
    let out = study()
        .env("STUDY_FAULT_INJECT", "crash:99")
        .args(["submit", "-w", "2", "-q", "--db"])
        .arg(&db2)
        .arg(&file)
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(1));
    // Each attempt crashed at the end of its warm-up (t = 20), which its heartbeat reported,
    // before the first checkpoint (t = 21): nothing is kept, and no progress is counted.
    assert_eq!(
        query(
            &db2,
            "SELECT DISTINCT simulated_time, resume_time FROM runs"
        ),
        "simulated_time,resume_time\n0,0\n"
    );
    let status = study()
        .args(["status", "tiny", "--db"])
        .arg(&db2)
        .output()
        .unwrap();
    let text = String::from_utf8(status.stdout).unwrap();
    assert!(text.contains("8 failed"), "{text}");
    assert!(
        text.contains("after 3 attempts: worker exited with exit status: 3"),
        "{text}"
    );
    study()
        .args(["retry", "tiny", "--db"])
        .arg(&db2)
        .assert()
        .success();
    assert_eq!(
        query(
            &db2,
            "SELECT state, attempts, count(*) FROM runs GROUP BY 1, 2"
        ),
        "state,attempts,count(*)\npending,0,8\n"
    );
    let out = on(&db2, &["resume", "tiny"]);
    assert!(out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("0 new, 0 to extend, 8 unchanged, 8 of them pending, run now"),
        "{err}"
    );
    assert_eq!(
        query(&db2, "SELECT state, count(*) FROM runs GROUP BY 1"),
        "state,count(*)\ndone,8\n"
    );
    // The retry reset the count, not the history: each run keeps its three failed attempts
    // and then its successful fourth, one row each.
    assert_eq!(
        query(
            &db2,
            "SELECT attempt, outcome, count(*) FROM attempts GROUP BY 1, 2 ORDER BY 1"
        ),
        "attempt,outcome,count(*)\n1,failed,8\n2,failed,8\n3,failed,8\n4,done,8\n"
    );
}

/// Starts a long sweep in the background and waits until two runs are running (the caller
/// waits for the child).
#[allow(clippy::zombie_processes)]
fn start_long_sweep(d: &Dir, db: &Path) -> std::process::Child {
    let file = d.write(
        "long.toml",
        &tiny(1.0e6).replace("name = \"tiny\"", "name = \"long\""),
    );
    start_sweep(&["submit", file.to_str().unwrap()], db)
}

/// Starts `study ARGS -w 2 -q --db DB` in the background and waits until two runs are running.
#[allow(clippy::zombie_processes)]
fn start_sweep(args: &[&str], db: &Path) -> std::process::Child {
    let child = std::process::Command::new(bin())
        .args(args)
        .args(["-w", "2", "-q", "--db"])
        .arg(db)
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let start = Instant::now();
    loop {
        std::thread::sleep(Duration::from_millis(100));
        if db.exists() {
            let out = study()
                .args(["query", "--csv", "--db"])
                .arg(db)
                .arg("SELECT count(*) FROM runs WHERE state = 'running' AND pid IS NOT NULL")
                .output()
                .unwrap();
            if String::from_utf8_lossy(&out.stdout).lines().nth(1) == Some("2") {
                return child;
            }
        }
        assert!(
            start.elapsed() < Duration::from_secs(60),
            "no workers started"
        );
    }
}

/// The simulated time of every pending run of `start_long_sweep` is where its next attempt
/// starts: 0, or the time of a checkpoint (written at the first sample at or after each
/// multiple of `checkpoint_every` = 20: t = 21, 40, 60, ...), never a heartbeat's (the first
/// at the warm-up's end, t = 20, then any sample time).
fn assert_progress_is_at_a_checkpoint(db: &Path, how: &str) {
    assert_eq!(
        query(
            db,
            "SELECT count(*) FROM runs WHERE coalesce(simulated_time, 0) <> 0
                 AND simulated_time <> 21
                 AND NOT (simulated_time >= 40 AND simulated_time = CAST(simulated_time AS INTEGER)
                          AND CAST(simulated_time AS INTEGER) % 20 = 0)"
        ),
        "count(*)\n0\n",
        "{how}: {}",
        query(db, "SELECT state, simulated_time, resume_time FROM runs")
    );
    assert_eq!(
        query(
            db,
            "SELECT count(*) FROM runs WHERE resume_time IS NOT NULL
                 AND resume_time <> simulated_time"
        ),
        "count(*)\n0\n",
        "{how}"
    );
}

#[test]
fn ctrl_c_and_cancel_stop_the_sweep_and_leave_runs_pending() {
    for how in ["sigint", "cancel"] {
        let d = Dir::new();
        let db = d.path("s.db");
        let mut child = start_long_sweep(&d, &db);
        let pids = query(&db, "SELECT pid FROM runs WHERE state = 'running'");
        if how == "sigint" {
            std::process::Command::new("kill")
                .args(["-INT", &child.id().to_string()])
                .status()
                .unwrap();
        } else {
            study()
                .args(["cancel", "long", "--db"])
                .arg(&db)
                .assert()
                .success();
        }
        let status = child.wait().unwrap();
        assert_eq!(status.code(), Some(130), "{how}");
        let mut err = String::new();
        std::io::Read::read_to_string(child.stderr.as_mut().unwrap(), &mut err).unwrap();
        assert!(err.contains("pending again"), "{how}: {err}");
        assert_eq!(
            query(&db, "SELECT state, count(*) FROM runs GROUP BY 1"),
            "state,count(*)\npending,8\n",
            "{how}"
        );
        assert_eq!(
            query(&db, "SELECT outcome, count(*) FROM attempts GROUP BY 1"),
            "outcome,count(*)\ninterrupted,2\n"
        );
        assert_progress_is_at_a_checkpoint(&db, how);
        if how == "sigint" {
            // What a resume would run: the pending runs, listed as such.
            let dry = on(&db, &["resume", "long", "--dry-run"]);
            let dry = String::from_utf8_lossy(&dry.stdout);
            assert!(
                dry.contains("8 runs to run (0 new, 0 to extend, 8 pending)"),
                "{dry}"
            );
            // Resumed and interrupted again: the second attempts are new rows, the first kept.
            let mut again = start_sweep(&["resume", "long"], &db);
            std::process::Command::new("kill")
                .args(["-INT", &again.id().to_string()])
                .status()
                .unwrap();
            assert_eq!(again.wait().unwrap().code(), Some(130));
            assert_eq!(
                query(
                    &db,
                    "SELECT attempt, outcome, count(*) FROM attempts GROUP BY 1, 2 ORDER BY 1"
                ),
                "attempt,outcome,count(*)\n1,interrupted,2\n2,interrupted,2\n"
            );
            assert_progress_is_at_a_checkpoint(&db, "sigint, resumed");
        }
        // The workers are gone.
        for pid in pids.lines().skip(1) {
            std::thread::sleep(Duration::from_millis(200));
            let stat = std::fs::read_to_string(format!("/proc/{pid}/stat")).unwrap_or_default();
            assert!(
                stat.is_empty() || stat.contains(") Z"),
                "worker {pid} still running: {stat}"
            );
        }
        // No half-written checkpoint is left by a worker stopped while writing one.
        let dir = PathBuf::from(format!("{}.checkpoints", db.display()));
        let tmp: Vec<_> = std::fs::read_dir(&dir)
            .into_iter()
            .flatten()
            .flatten()
            .filter(|e| e.file_name().to_string_lossy().contains(".tmp."))
            .collect();
        assert!(tmp.is_empty(), "{how}: {tmp:?}");
    }
}

#[test]
fn a_longer_duration_extends_finished_runs_to_the_results_of_a_longer_run() {
    let d = Dir::new();
    let short = d.write("short.toml", &tiny(40.0));
    let long = d.write("long.toml", &tiny(90.0));
    let db = d.path("extended.db");
    assert!(submit(&d, &short, &db).status.success());
    let out = submit(&d, &long, &db);
    assert!(
        String::from_utf8_lossy(&out.stderr).contains("0 new, 8 to extend"),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let fresh = d.path("fresh.db");
    assert!(submit(&d, &long, &fresh).status.success());
    assert_eq!(results(&db), results(&fresh));
    assert_eq!(
        query(&db, "SELECT DISTINCT measured_time FROM runs"),
        "measured_time\n90\n"
    );
    // Back to the shorter file: the longer runs are kept, and the submit says so.
    let out = submit(&d, &short, &db);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("8 unchanged, 8 of them finished with a longer duration than asked, kept"),
        "{err}"
    );
    assert_eq!(results(&db), results(&fresh));
    // A dry run says it too.
    let dry = dry_run(&short, &db);
    assert!(
        String::from_utf8_lossy(&dry.stdout).contains(
            "nothing to run: every run is recorded, and none is pending \
             (8 finished with a longer duration than asked would be kept)"
        ),
        "{}",
        String::from_utf8_lossy(&dry.stdout)
    );
}

#[test]
fn runs_dropped_from_the_file_are_orphaned_not_deleted() {
    let d = Dir::new();
    let db = d.path("s.db");
    assert!(
        submit(&d, &d.write("a.toml", &tiny(30.0)), &db)
            .status
            .success()
    );
    let fewer = tiny(30.0).replace("system.n_b = [5, 10]", "system.n_b = [5]");
    let b = d.write("b.toml", &fewer);
    // Another file under the same name: said, in case it was a copy left unrenamed; a dry
    // run says it before anything is recorded.
    let warned = |out: &std::process::Output| {
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(
            err.contains("warning: study tiny was last submitted from") && err.contains("a.toml"),
            "{err}"
        );
    };
    let dry = dry_run(&b, &db);
    assert!(dry.status.success());
    warned(&dry);
    let said = String::from_utf8_lossy(&dry.stderr);
    assert!(
        said.contains("it would become") && said.contains("would be orphaned"),
        "{said}"
    );
    let out = submit(&d, &b, &db);
    assert!(out.status.success());
    warned(&out);
    assert!(String::from_utf8_lossy(&out.stderr).contains("it is now"));
    // The same file edited in place is not: b.toml again, with other text.
    let edited = format!("# edited\n{fewer}");
    let again = submit(&d, &d.write("b.toml", &edited), &db);
    assert!(again.status.success());
    assert!(!String::from_utf8_lossy(&again.stderr).contains("warning"));
    let text = String::from_utf8(
        study()
            .args(["status", "--db"])
            .arg(&db)
            .output()
            .unwrap()
            .stdout,
    )
    .unwrap();
    assert!(
        text.contains("tiny: 4 runs: 4 done") && text.contains("4 orphaned"),
        "{text}"
    );
    assert_eq!(query(&db, "SELECT count(*) FROM runs"), "count(*)\n8\n");
}

#[test]
fn bad_input_is_one_line_with_status_2_and_leaves_the_database_unchanged() {
    let d = Dir::new();
    let db = d.path("s.db");
    assert!(
        submit(&d, &d.write("ok.toml", &tiny(20.0)), &db)
            .status
            .success()
    );
    let before = std::fs::read(&db).unwrap();
    let good = tiny(20.0);
    for (name, text, expect) in [
        (
            "malformed",
            good.replace("[study]", "[study"),
            "malformed TOML at line 2",
        ),
        (
            "unknown key",
            good.replace("replicas = 2", "replica = 2"),
            "did you mean `replicas`?",
        ),
        (
            "unknown spec key",
            good.replace("n_total = 60", "n_totl = 60"),
            "base.system.n_totl",
        ),
        (
            "wrong type",
            good.replace("width = 10.0", "width = \"wide\""),
            "base.system.width",
        ),
        ("empty grid", good.replace("[5, 10]", "[]"), "empty grid"),
        (
            "grid key without its underscore",
            good.replace("system.n_b = [5, 10]", "system.nb = [5, 10]"),
            "did you mean `n_b`?",
        ),
        (
            "duplicate cases",
            format!("{good}\n[[cases]]\nsystem.n_b = 3\n[[cases]]\nsystem.n_b = 3\n"),
            "duplicate cases",
        ),
        (
            "alpha",
            good.replace("[0.5, 0.8]", "[0.5, 1.8]"),
            "grid.system.alpha_b",
        ),
        (
            "n_b",
            good.replace("[5, 10]", "[5, 100]"),
            "grid.system.n_b",
        ),
        (
            "negative size",
            good.replace("width = 10.0", "width = -10.0"),
            "base.system.width",
        ),
        (
            "duration not whole sample intervals",
            tiny(20.5),
            "not a whole number of run.sample_interval",
        ),
    ] {
        let file = d.write(&format!("{}.toml", name.replace(' ', "_")), &text);
        let out = study()
            .args(["submit", "--db"])
            .arg(&db)
            .arg(&file)
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{name}: {err}");
        assert_eq!(err.trim_end().lines().count(), 1, "{name}: {err}");
        assert!(
            err.contains(expect) && err.contains(&file.display().to_string()),
            "{name}: {err}"
        );
    }
    assert_eq!(std::fs::read(&db).unwrap(), before, "the database changed");
    // A database that is not ours, a read-only one, one from a newer schema.
    let foreign = d.path("foreign.db");
    rusqlite::Connection::open(&foreign)
        .unwrap()
        .execute_batch("CREATE TABLE t (x)")
        .unwrap();
    let out = study()
        .args(["submit", "--db"])
        .arg(&foreign)
        .arg(d.path("ok.toml"))
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("not a study database"));
    let newer = d.path("newer.db");
    std::fs::copy(&db, &newer).unwrap();
    rusqlite::Connection::open(&newer)
        .unwrap()
        .execute_batch("PRAGMA user_version = 99")
        .unwrap();
    for args in [
        vec!["status"],
        vec!["submit", d.path("ok.toml").to_str().unwrap()],
    ] {
        let out = study()
            .args(&args)
            .arg("--db")
            .arg(&newer)
            .output()
            .unwrap();
        assert_eq!(out.status.code(), Some(2));
        assert!(String::from_utf8_lossy(&out.stderr).contains("newer than this study"));
    }
    let ro = d.path("ro.db");
    std::fs::copy(&db, &ro).unwrap();
    let mut perm = std::fs::metadata(&ro).unwrap().permissions();
    perm.set_readonly(true);
    std::fs::set_permissions(&ro, perm).unwrap();
    let out = study()
        .args(["submit", "--db"])
        .arg(&ro)
        .arg(d.path("ok.toml"))
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("read-only"));
    // Paths that are not a database file; an empty file is left empty by a reader.
    let empty = d.path("empty.db");
    std::fs::write(&empty, b"").unwrap();
    for (path, expect) in [
        (
            d.dir.path().to_path_buf(),
            "a directory, not a database file",
        ),
        (PathBuf::from("/dev/null"), "not a regular file"),
        (empty.clone(), "not a study database (it is empty"),
    ] {
        for args in [vec!["status"], vec!["query", "SELECT 1"]] {
            let out = study().args(&args).arg("--db").arg(&path).output().unwrap();
            let err = String::from_utf8_lossy(&out.stderr);
            assert_eq!(out.status.code(), Some(2), "{path:?} {args:?}: {err}");
            assert!(
                err.contains(expect) && err.trim_end().lines().count() == 1,
                "{path:?} {args:?}: {err}"
            );
        }
    }
    // To a dry run (a submit), an empty file is a database with no runs yet.
    let out = dry_run(&d.path("ok.toml"), &empty);
    assert!(
        out.status.success() && String::from_utf8_lossy(&out.stdout).contains("(new)"),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let out = study()
        .current_dir(d.dir.path())
        .env("STUDY_SLURM_MAX_ARRAY_SIZE", "1001")
        .args([
            "submit",
            "--backend",
            "slurm",
            "--time",
            "1:00:00",
            "--dry-run",
            "--db",
        ])
        .arg(&empty)
        .arg(d.path("ok.toml"))
        .output()
        .unwrap();
    assert!(
        out.status.success() && String::from_utf8_lossy(&out.stdout).contains("runs to submit"),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert_eq!(std::fs::metadata(&empty).unwrap().len(), 0);
    for backend in ["local", "slurm"] {
        let out = study()
            .current_dir(d.dir.path())
            .args(["submit", "--backend", backend, "--db"])
            .arg(d.dir.path())
            .arg(d.path("ok.toml"))
            .output()
            .unwrap();
        assert_eq!(out.status.code(), Some(2), "{backend}");
        assert!(
            String::from_utf8_lossy(&out.stderr).contains("a directory"),
            "{backend}"
        );
        // Refused before a Slurm spool is made beside it.
        let spool = format!("{}.spool", d.dir.path().display());
        assert!(!Path::new(&spool).exists(), "{spool}");
    }
    // The commands without a database refuse --db rather than ignore it, before running.
    for args in [
        vec!["run", "spec.toml"],
        vec!["bench", "--quick"],
        vec!["stress"],
    ] {
        let out = study().arg("--db").arg(&db).args(&args).output().unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{args:?}: {err}");
        assert!(
            err.contains(&format!("study {} uses no database", args[0])),
            "{args:?}: {err}"
        );
    }
}

#[test]
fn dry_run_lists_the_runs_with_ids_seeds_and_a_cost() {
    let d = Dir::new();
    let file = d.write("tiny.toml", &tiny(20.0));
    let db = d.path("s.db");
    let out = dry_run(&file, &db);
    assert!(out.status.success());
    let text = String::from_utf8(out.stdout).unwrap();
    assert_eq!(
        text.lines().filter(|l| l.ends_with("(new)")).count(),
        8,
        "{text}"
    );
    assert!(text.contains("estimated cost"));
    assert!(!db.exists(), "a dry run creates no database");
}
