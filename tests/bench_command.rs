//! End-to-end test of `study bench`: which binary measured comes first, then the table, and
//! the CSV beside it has the documented columns. (The speeds themselves are measured, never
//! asserted: this machine is shared.)

use assert_cmd::Command;
use std::ffi::OsStr;

/// `study ARGS…`'s stdout; the command must succeed.
fn stdout<I: IntoIterator<Item = S>, S: AsRef<OsStr>>(args: I) -> String {
    let assert = Command::cargo_bin("study")
        .unwrap()
        .args(args)
        .assert()
        .success();
    String::from_utf8(assert.get_output().stdout.clone()).unwrap()
}

#[test]
fn bench_names_the_binary_first_then_what_it_measured_and_writes_the_csv() {
    let dir = tempfile::tempdir().unwrap();
    let csv = dir.path().join("bench.csv");
    // `study --version` prints "study VERSION (commit …, … build)", as the bench's first line.
    let version = stdout(["--version"]);
    let out = stdout([
        OsStr::new("bench"),
        OsStr::new("--quick"),
        OsStr::new("--only"),
        OsStr::new("fig1a (N"),
        OsStr::new("--csv"),
        csv.as_os_str(),
    ]);
    let lines: Vec<&str> = out.lines().collect();
    assert_eq!(lines[0], version.trim(), "{out}");
    assert!(lines[1].starts_with("case ") && lines[1].contains("ns/coll"));
    assert!(lines[2].starts_with("fig1a (N=680, open bed)"), "{out}");
    assert_eq!(lines.len(), 3, "only the case asked for: {out}");
    let csv = std::fs::read_to_string(&csv).unwrap();
    let mut rows = csv.lines();
    assert_eq!(
        rows.next(),
        Some(
            "case,n,collisions,events,pair_events,floor_events,cell_events,stale_events,wall_s,\
             collisions_per_s,events_per_s,ns_per_collision,ns_per_event,bytes_per_disk,peak_rss_mib"
        )
    );
    assert!(
        rows.next()
            .unwrap()
            .starts_with("\"fig1a (N=680, open bed)\",680,")
    );
    assert_eq!(rows.next(), None);
    // Without an engine case (no table) the binary is still named first.
    let out = stdout(["bench", "--quick", "--only", "status"]);
    let lines: Vec<&str> = out.lines().collect();
    assert_eq!(lines[0], version.trim(), "{out}");
    assert!(lines[1].starts_with("study status, one study of 10000 runs: "));
}
