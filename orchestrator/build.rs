//! Records the git commit the binary was built from (`study --version`, run provenance), and
//! whether it was built with a profile (`scripts/pgo-build.sh`).
use std::process::Command;

fn main() {
    let commit = Command::new("git")
        .args(["rev-parse", "--short=12", "HEAD"])
        .output()
        .ok()
        .filter(|o| o.status.success())
        .map(|o| String::from_utf8_lossy(&o.stdout).trim().to_string())
        .unwrap_or_else(|| "unknown".to_string());
    // `--no-optional-locks`: a plain `git status` refreshes .git/index when the files' stat
    // data is stale (as in a fresh clone), and that write would make the next `cargo` run
    // this script again and relink the binary.
    let dirty = Command::new("git")
        .args([
            "--no-optional-locks",
            "status",
            "--porcelain",
            "--untracked-files=no",
        ])
        .output()
        .ok()
        .filter(|o| o.status.success())
        .is_some_and(|o| !o.stdout.is_empty());
    let suffix = if dirty { "-dirty" } else { "" };
    println!("cargo:rustc-env=STUDY_GIT_COMMIT={commit}{suffix}");
    // The flags rustc compiles this package with, 0x1f-separated (Cargo's build-script
    // environment), whether given by RUSTFLAGS or by a config file.
    let flags = std::env::var("CARGO_ENCODED_RUSTFLAGS").unwrap_or_default();
    let build = if flags.contains("profile-use") {
        "PGO build"
    } else if flags.contains("profile-generate") {
        "instrumented build"
    } else {
        "plain build"
    };
    println!("cargo:rustc-env=STUDY_BUILD={build}");
    println!("cargo:rerun-if-env-changed=CARGO_ENCODED_RUSTFLAGS");
    // A commit or a `git add` changes HEAD or the index; an edit not yet added changes only
    // the sources, which are watched too, so that "-dirty" is said of every binary built
    // from uncommitted sources (a directory is scanned whole).
    for p in [
        "../.git/HEAD",
        "../.git/index",
        "src",
        "../engine/src",
        "../src",
        "../migrations",
    ] {
        println!("cargo:rerun-if-changed={p}");
    }
}
