//! End-to-end tests of the Slurm backend through the real `study` binary and a real Slurm on
//! this machine (`scripts/local-slurm.sh`; facts in scripts/README.md): a tiny study through
//! job arrays to the local backend's results, bit for bit; requeued, signalled and cancelled
//! tasks; `study cancel`; failing tasks; status while arrays run. Without a reachable Slurm
//! these tests say so and pass, unless `STUDY_REQUIRE_SLURM=1` (CI), where they start it with
//! `scripts/local-slurm.sh start` and fail if it cannot. The tests that need no Slurm (dry
//! run, bad options, the worker's file mode) always run.

use assert_cmd::Command;
use std::collections::BTreeMap;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::Stdio;
use std::sync::{Mutex, MutexGuard, OnceLock};
use std::time::{Duration, Instant};

fn study() -> Command {
    Command::cargo_bin("study").unwrap()
}

/// Whether Slurm answers (`scontrol ping` says UP).
fn slurm_answers() -> bool {
    std::process::Command::new("timeout")
        .args(["10", "scontrol", "ping"])
        .stderr(Stdio::null())
        .output()
        .is_ok_and(|o| String::from_utf8_lossy(&o.stdout).contains(" is UP"))
}

/// Slurm for a test: `None` (skip) when none is reachable, unless STUDY_REQUIRE_SLURM=1.
/// The tests that use it run one at a time (the local Slurm runs 2 tasks at once).
fn slurm(test: &str) -> Option<MutexGuard<'static, ()>> {
    static UP: OnceLock<bool> = OnceLock::new();
    static ONE_AT_A_TIME: Mutex<()> = Mutex::new(());
    let up = *UP.get_or_init(|| {
        if slurm_answers() {
            return true;
        }
        if std::env::var("STUDY_REQUIRE_SLURM").as_deref() != Ok("1") {
            return false;
        }
        let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("scripts/local-slurm.sh");
        let out = std::process::Command::new(&script)
            .arg("start")
            .output()
            .unwrap();
        assert!(
            out.status.success() && slurm_answers(),
            "STUDY_REQUIRE_SLURM=1 but Slurm cannot be started: {}",
            String::from_utf8_lossy(&out.stderr)
        );
        true
    });
    if !up {
        // Straight to stderr, past the test harness's capture, so that the skip is seen.
        let _ = writeln!(
            std::io::stderr(),
            "skipped {test}: no Slurm reachable (scripts/local-slurm.sh start, or set \
             STUDY_REQUIRE_SLURM=1 to make this a failure)"
        );
        return None;
    }
    Some(ONE_AT_A_TIME.lock().unwrap_or_else(|e| e.into_inner()))
}

/// A tiny study: 60 disks in a 10σ-wide box, one point per `n_b`, two replicas; `slurm`
/// goes first (a `[slurm]` table, or a top-level key).
fn tiny(duration: f64, n_b: &[u32], slurm: &str) -> String {
    format!(
        r#"{slurm}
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

[grid]
system.n_b = {n_b:?}
system.alpha_b = [0.5]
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

fn text(out: &std::process::Output) -> String {
    format!(
        "{}{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    )
}

fn run_ok(cmd: &mut Command) -> String {
    let out = cmd.output().unwrap();
    assert!(out.status.success(), "{}", text(&out));
    text(&out)
}

fn sql(db: &Path, q: &str) -> Vec<Vec<String>> {
    let conn = rusqlite::Connection::open(db).unwrap();
    let mut stmt = conn.prepare(q).unwrap();
    let n = stmt.column_count();
    stmt.query_map([], |r| {
        (0..n)
            .map(|i| {
                r.get_ref(i).map(|v| match v {
                    rusqlite::types::ValueRef::Null => "NULL".to_string(),
                    rusqlite::types::ValueRef::Integer(i) => i.to_string(),
                    rusqlite::types::ValueRef::Real(f) => f.to_string(),
                    rusqlite::types::ValueRef::Text(t) => String::from_utf8_lossy(t).into(),
                    rusqlite::types::ValueRef::Blob(_) => "<blob>".into(),
                })
            })
            .collect()
    })
    .unwrap()
    .collect::<Result<_, _>>()
    .unwrap()
}

fn one(db: &Path, q: &str) -> String {
    sql(db, q).remove(0).remove(0)
}

/// The scalars table, bit for bit.
fn scalars(db: &Path) -> BTreeMap<(String, String), (u64, u64)> {
    let conn = rusqlite::Connection::open(db).unwrap();
    let mut stmt = conn
        .prepare("SELECT run_id, name, value, error FROM scalars")
        .unwrap();
    stmt.query_map([], |r| {
        Ok((
            (r.get(0)?, r.get(1)?),
            (r.get::<_, f64>(2)?.to_bits(), r.get::<_, f64>(3)?.to_bits()),
        ))
    })
    .unwrap()
    .collect::<Result<_, _>>()
    .unwrap()
}

fn local_reference(d: &Dir, file: &Path) -> PathBuf {
    let db = d.path("local.db");
    run_ok(
        study()
            .args(["submit", "-q", "-w", "2", "--db"])
            .arg(&db)
            .arg(file),
    );
    db
}

/// Polls `study status tiny` (which collects) until no run is held by Slurm; returns every
/// status text seen.
fn wait_collected(db: &Path, limit: Duration) -> Vec<String> {
    let start = Instant::now();
    let mut seen = Vec::new();
    loop {
        let status = run_ok(study().args(["status", "tiny", "--db"]).arg(db));
        seen.push(status);
        if one(db, "SELECT count(*) FROM runs WHERE state = 'running'") == "0" {
            return seen;
        }
        assert!(
            start.elapsed() < limit,
            "runs still in Slurm after {limit:?}: {}",
            seen.last().unwrap()
        );
        std::thread::sleep(Duration::from_millis(500));
    }
}

/// Waits until `cond` holds (polling every 200 ms), failing after `limit` with the queue.
fn wait_for(what: &str, limit: Duration, mut cond: impl FnMut() -> bool) {
    let start = Instant::now();
    while !cond() {
        if start.elapsed() > limit {
            let queue = std::process::Command::new("squeue")
                .args(["-h", "-r", "-o", "%i %T %r"])
                .output()
                .map(|o| String::from_utf8_lossy(&o.stdout).into_owned())
                .unwrap_or_default();
            panic!("timed out waiting for {what}; the queue:\n{queue}");
        }
        std::thread::sleep(Duration::from_millis(200));
    }
}

/// `JobState` of one array task, from `scontrol show job -o JOB_TASK`.
fn task_state(job: &str, task: u32) -> String {
    let out = std::process::Command::new("scontrol")
        .args(["show", "job", "-o", &format!("{job}_{task}")])
        .output()
        .unwrap();
    let line = String::from_utf8_lossy(&out.stdout).to_string();
    line.split_whitespace()
        .find_map(|f| f.strip_prefix("JobState="))
        .unwrap_or("MISSING")
        .to_string()
}

fn run_of_task(db: &Path, job: &str, task: u32) -> String {
    one(
        db,
        &format!("SELECT id FROM runs WHERE slurm_job = '{job}' AND slurm_task = {task}"),
    )
}

const RESOURCES: &str = r#"
[slurm]
partition = "debug"
time = "10:00"
mem = "200M"
max_running = 2
"#;

#[test]
fn a_tiny_study_through_slurm_arrays_gives_the_local_backends_results() {
    let Some(_slurm) = slurm("a_tiny_study_through_slurm_arrays_gives_the_local_backends_results")
    else {
        return;
    };
    let d = Dir::new();
    let file = d.write("tiny.toml", &tiny(60.0, &[5, 10, 20, 30], RESOURCES));
    let t = Instant::now();
    let reference = local_reference(&d, &file);
    let local_s = t.elapsed().as_secs_f64();

    let db = d.path("slurm.db");
    let spool = d.path("shared/spool");
    let t = Instant::now();
    // 8 runs in arrays of at most 5 tasks: two arrays, as above MaxArraySize.
    let out = run_ok(
        study()
            .env("STUDY_SLURM_MAX_ARRAY_SIZE", "5")
            .args(["submit", "--backend", "slurm", "--db"])
            .arg(&db)
            .arg("--spool")
            .arg(&spool)
            .arg(&file),
    );
    assert!(out.contains("8 runs submitted to Slurm (arrays "), "{out}");
    let arrays = sql(
        &db,
        "SELECT job, tasks FROM slurm_arrays ORDER BY CAST(job AS INTEGER)",
    );
    assert_eq!(arrays.len(), 2, "{arrays:?}");
    assert_eq!((arrays[0][1].as_str(), arrays[1][1].as_str()), ("5", "3"));
    let seen = wait_collected(&db, Duration::from_secs(180));
    let slurm_s = t.elapsed().as_secs_f64();
    eprintln!(
        "tiny study (8 runs of 80 time units): local backend {local_s:.1} s, through Slurm \
         {slurm_s:.1} s (submit to collected, {} status calls)",
        seen.len()
    );
    // Status while the arrays ran showed the queue.
    assert!(
        seen.iter()
            .any(|s| s.contains("slurm array ") && (s.contains("queued") || s.contains("running"))),
        "{seen:#?}"
    );
    assert_eq!(
        scalars(&db),
        scalars(&reference),
        "results differ from the local backend's"
    );
    assert!(!scalars(&db).is_empty());
    // Every run done once, through its array task; every result file ingested once.
    assert_eq!(
        sql(
            &db,
            "SELECT state, backend, count(*), count(DISTINCT slurm_job || '_' || slurm_task) FROM runs GROUP BY 1, 2"
        ),
        vec![vec!["done", "slurm", "8", "8"]]
    );
    assert_eq!(
        sql(&db, "SELECT outcome, count(*) FROM attempts GROUP BY 1"),
        vec![vec!["done", "8"]]
    );
    // Provenance from the array tasks' worker, the same binary as the local reference's.
    let provenance = "SELECT DISTINCT engine_version, git_commit, build FROM runs";
    assert_eq!(sql(&db, provenance), sql(&reference, provenance));
    assert_eq!(sql(&db, provenance).len(), 1);
    assert!(
        sql(&db, provenance)[0].iter().all(|v| v != "NULL"),
        "provenance missing"
    );
    let spool_dir = spool.canonicalize().unwrap();
    let names: Vec<String> = std::fs::read_dir(&spool_dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    assert_eq!(
        names
            .iter()
            .filter(|n| n.ends_with(".result.ingested"))
            .count(),
        8
    );
    assert_eq!(names.iter().filter(|n| n.ends_with(".result")).count(), 0);
    assert_eq!(names.iter().filter(|n| n.ends_with(".job")).count(), 8);
    assert_eq!(names.iter().filter(|n| n.starts_with("array-")).count(), 2);
    let script =
        std::fs::read_to_string(spool_dir.join(format!("array-{}.sh", arrays[0][0]))).unwrap();
    for line in [
        "#SBATCH --partition=debug",
        "#SBATCH --time=10:00",
        "#SBATCH --mem=200M",
    ] {
        assert!(script.contains(line), "{script}");
    }
    // Collecting again stores nothing twice; re-submitting submits nothing.
    let again = run_ok(study().args(["collect", "--db"]).arg(&db));
    assert!(again.contains("no runs in Slurm"), "{again}");
    let resubmit = run_ok(
        study()
            .args(["submit", "--backend", "slurm", "--db"])
            .arg(&db)
            .arg("--spool")
            .arg(&spool)
            .arg(&file),
    );
    assert!(resubmit.contains("nothing to submit"), "{resubmit}");
    assert_eq!(one(&db, "SELECT count(*) FROM slurm_arrays"), "2");
    assert_eq!(
        one(
            &db,
            "SELECT count(*) FROM (SELECT run_id, name FROM scalars GROUP BY 1, 2 HAVING count(*) > 1)"
        ),
        "0"
    );
}

#[test]
fn requeued_signalled_and_cancelled_tasks_end_with_complete_unduplicated_results() {
    let Some(_slurm) =
        slurm("requeued_signalled_and_cancelled_tasks_end_with_complete_unduplicated_results")
    else {
        return;
    };
    let d = Dir::new();
    // 6 runs of 220 samples; slowed to ~2 s each so that tasks can be caught running.
    let file = d.write("tiny.toml", &tiny(200.0, &[5, 10, 20], RESOURCES));
    let reference = local_reference(&d, &file);
    let db = d.path("slurm.db");
    run_ok(
        study()
            .env("STUDY_FAULT_INJECT", "slow:10")
            .args(["submit", "--backend", "slurm", "--db"])
            .arg(&db)
            .arg(&file),
    );
    let job = one(&db, "SELECT job FROM slurm_arrays");
    let spool = PathBuf::from(one(&db, "SELECT spool FROM slurm_arrays"));
    let (r0, r1) = (run_of_task(&db, &job, 0), run_of_task(&db, &job, 1));
    // Tasks 0 and 1 running, each with a checkpoint written: requeue 0 (scontrol requeue:
    // SIGTERM, rerun ~12 s later), send 1 the time-limit warning (SIGUSR1: it checkpoints and
    // requeues itself), cancel task 2 while it waits (it leaves no trace in the queue).
    wait_for(
        "tasks 0 and 1 running with checkpoints",
        Duration::from_secs(60),
        || {
            task_state(&job, 0) == "RUNNING"
                && task_state(&job, 1) == "RUNNING"
                && spool.join(format!("{r0}.ckpt")).exists()
                && spool.join(format!("{r1}.ckpt")).exists()
        },
    );
    assert!(
        std::process::Command::new("scontrol")
            .args(["requeue", &format!("{job}_0")])
            .status()
            .unwrap()
            .success()
    );
    // SIGUSR1 straight to the worker, as `--signal=B:USR1@...` does (`scancel --signal`
    // retries while the task is requeueing and would signal its rerun too).
    let log1 = std::fs::read_to_string(spool.join(format!("logs/{job}_1.out"))).unwrap();
    let pid = log1
        .split("\"pid\":")
        .nth(1)
        .and_then(|rest| rest.split(',').next())
        .unwrap_or_else(|| panic!("no worker pid in the log: {log1}"))
        .to_string();
    assert!(
        std::process::Command::new("kill")
            .args(["-USR1", &pid])
            .status()
            .unwrap()
            .success()
    );
    assert!(
        std::process::Command::new("scancel")
            .arg(format!("{job}_2"))
            .status()
            .unwrap()
            .success()
    );
    // Then cancel task 3 once it runs.
    wait_for("task 3 running", Duration::from_secs(60), || {
        task_state(&job, 3) == "RUNNING"
    });
    assert!(
        std::process::Command::new("scancel")
            .arg(format!("{job}_3"))
            .status()
            .unwrap()
            .success()
    );
    let seen = wait_collected(&db, Duration::from_secs(240));
    assert!(
        seen.iter().any(|s| s.contains("requeued by Slurm")),
        "{seen:#?}"
    );
    // The cancelled runs are pending; re-submitting submits exactly them.
    let (r2, r3) = (run_of_task(&db, &job, 2), run_of_task(&db, &job, 3));
    assert_eq!(
        sql(
            &db,
            "SELECT id FROM runs WHERE state = 'pending' ORDER BY id"
        ),
        {
            let mut v = vec![vec![r2.clone()], vec![r3.clone()]];
            v.sort();
            v
        }
    );
    let out = run_ok(
        study()
            .args(["submit", "--backend", "slurm", "--db"])
            .arg(&db)
            .arg(&file),
    );
    assert!(out.contains("2 runs submitted to Slurm"), "{out}");
    wait_collected(&db, Duration::from_secs(120));
    assert_eq!(
        scalars(&db),
        scalars(&reference),
        "results differ from the local backend's"
    );
    assert_eq!(
        one(&db, "SELECT count(*) FROM runs WHERE state = 'done'"),
        "6"
    );
    let outcomes = |id: &str| {
        sql(
            &db,
            &format!("SELECT outcome FROM attempts WHERE run_id = '{id}' ORDER BY attempt"),
        )
        .into_iter()
        .map(|r| r[0].clone())
        .collect::<Vec<_>>()
    };
    assert_eq!(outcomes(&r0), ["requeued", "done"]);
    assert_eq!(outcomes(&r1), ["requeued", "done"]);
    assert_eq!(outcomes(&r2), ["cancelled", "done"]);
    assert_eq!(outcomes(&r3), ["cancelled", "done"]);
    // The requeued tasks continued from their checkpoints.
    for task in [0, 1] {
        let log = std::fs::read_to_string(spool.join(format!("logs/{job}_{task}.out"))).unwrap();
        assert!(log.contains("restart 1"), "{log}");
        assert!(
            log.lines().any(|l| l.contains("\"type\":\"started\"") && !l.contains("\"resumed_from\":null")),
            "task {task} did not resume from its checkpoint:\n{log}"
        );
    }
    // Nothing stored twice.
    assert_eq!(
        one(
            &db,
            "SELECT count(*) FROM (SELECT run_id, name FROM scalars GROUP BY 1, 2 HAVING count(*) > 1)"
        ),
        "0"
    );
    // Attempts held against the runs: none (cancelled and requeued attempts do not count).
    assert_eq!(one(&db, "SELECT max(attempts) FROM runs"), "1");
}

#[test]
fn study_cancel_scancels_the_tasks_and_their_runs_continue_from_checkpoints() {
    let Some(_slurm) =
        slurm("study_cancel_scancels_the_tasks_and_their_runs_continue_from_checkpoints")
    else {
        return;
    };
    let d = Dir::new();
    let file = d.write("tiny.toml", &tiny(100.0, &[5, 10], ""));
    let reference = local_reference(&d, &file);
    let db = d.path("slurm.db");
    run_ok(
        study()
            .env("STUDY_FAULT_INJECT", "slow:50")
            .args(["submit", "--backend", "slurm", "--db"])
            .arg(&db)
            .arg(&file),
    );
    let job = one(&db, "SELECT job FROM slurm_arrays");
    let spool = PathBuf::from(one(&db, "SELECT spool FROM slurm_arrays"));
    let running: Vec<String> = (0..2).map(|t| run_of_task(&db, &job, t)).collect();
    wait_for(
        "two tasks running with checkpoints",
        Duration::from_secs(60),
        || {
            let status = run_ok(study().args(["status", "tiny", "--db"]).arg(&db));
            status.contains("2 running, 2 queued")
                && running
                    .iter()
                    .all(|r| spool.join(format!("{r}.ckpt")).exists())
        },
    );
    let out = run_ok(study().args(["cancel", "tiny", "--db"]).arg(&db));
    assert!(out.contains("cancelled 4 Slurm tasks of tiny"), "{out}");
    assert!(out.contains("4 runs pending again"), "{out}");
    let queue = std::process::Command::new("squeue")
        .args(["-h", "-j", &job])
        .output()
        .unwrap();
    assert_eq!(
        String::from_utf8_lossy(&queue.stdout).trim(),
        "",
        "tasks left in the queue"
    );
    assert_eq!(
        sql(&db, "SELECT state, count(*) FROM runs GROUP BY 1"),
        vec![vec!["pending", "4"]]
    );
    assert_eq!(
        sql(&db, "SELECT outcome, count(*) FROM attempts GROUP BY 1"),
        vec![vec!["cancelled", "4"]]
    );
    // The running tasks checkpointed on SIGTERM; the next submission continues from there.
    run_ok(
        study()
            .args(["submit", "--backend", "slurm", "--db"])
            .arg(&db)
            .arg(&file),
    );
    wait_collected(&db, Duration::from_secs(120));
    assert_eq!(scalars(&db), scalars(&reference));
    let second = one(&db, "SELECT max(CAST(job AS INTEGER)) FROM slurm_arrays");
    let resumed = running
        .iter()
        .filter(|r| {
            let task = one(
                &db,
                &format!("SELECT slurm_task FROM runs WHERE id = '{r}'"),
            );
            std::fs::read_to_string(spool.join(format!("logs/{second}_{task}.out")))
                .unwrap()
                .lines()
                .any(|l| l.contains("\"type\":\"started\"") && !l.contains("\"resumed_from\":null"))
        })
        .count();
    assert_eq!(resumed, 2, "the cancelled running tasks did not resume");
}

#[test]
fn failing_tasks_are_retried_with_their_exit_code_and_log_tail_then_failed() {
    let Some(_slurm) =
        slurm("failing_tasks_are_retried_with_their_exit_code_and_log_tail_then_failed")
    else {
        return;
    };
    let d = Dir::new();
    let file = d.write("tiny.toml", &tiny(40.0, &[5], ""));
    let db = d.path("slurm.db");
    let submit = |fault: &str| {
        run_ok(
            study()
                .env("STUDY_FAULT_INJECT", fault)
                .args(["submit", "-q", "--backend", "slurm", "--db"])
                .arg(&db)
                .arg(&file),
        )
    };
    // The first attempt of each run crashes (exit 3); re-submitting runs the second.
    submit("crash:1");
    wait_collected(&db, Duration::from_secs(60));
    assert_eq!(
        sql(
            &db,
            "SELECT state, attempts, count(*) FROM runs GROUP BY 1, 2"
        ),
        vec![vec!["pending", "1", "2"]]
    );
    let errors = sql(&db, "SELECT outcome, exit_code, error FROM attempts");
    for e in &errors {
        assert_eq!((e[0].as_str(), e[1].as_str()), ("failed", "3:0"), "{e:?}");
        assert!(
            e[2].contains("FAILED (exit code 3:0)") && e[2].contains("study: run "),
            "{e:?}"
        );
    }
    submit("crash:1");
    wait_collected(&db, Duration::from_secs(60));
    assert_eq!(
        sql(
            &db,
            "SELECT state, attempts, count(*) FROM runs GROUP BY 1, 2"
        ),
        vec![vec!["done", "2", "2"]]
    );
    // Always crashing: failed after 3 attempts, with the reason in status.
    let file2 = d.write(
        "other.toml",
        &tiny(40.0, &[5], "").replace("seed = 1", "seed = 2"),
    );
    let db2 = d.path("other.db");
    for _ in 0..3 {
        run_ok(
            study()
                .env("STUDY_FAULT_INJECT", "crash:99")
                .args(["submit", "-q", "--backend", "slurm", "--db"])
                .arg(&db2)
                .arg(&file2),
        );
        wait_collected(&db2, Duration::from_secs(60));
    }
    let status = run_ok(study().args(["status", "tiny", "--db"]).arg(&db2));
    assert!(status.contains("2 failed"), "{status}");
    assert!(status.contains("after 3 attempts: Slurm task"), "{status}");
    assert!(status.contains("FAILED (exit code 3:0)"), "{status}");
}

#[test]
fn dry_run_prints_the_batch_scripts_split_at_max_array_size() {
    let d = Dir::new();
    let file = d.write(
        "big.toml",
        &tiny(20.0, &[5], RESOURCES)
            .replace("replicas = 2", "replicas = 1500")
            .replace(
                "max_running = 2",
                "max_running = 7\nextra = [\"--exclusive\"]",
            ),
    );
    let db = d.path("s.db");
    let out = study()
        .env("STUDY_SLURM_MAX_ARRAY_SIZE", "1001")
        .args([
            "submit",
            "--backend",
            "slurm",
            "--dry-run",
            "--time",
            "1:00:00",
            "--db",
        ])
        .arg(&db)
        .arg(&file)
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", text(&out));
    let s = String::from_utf8(out.stdout).unwrap();
    assert!(
        s.contains("1500 runs to submit in 2 arrays (MaxArraySize 1001)"),
        "{s}"
    );
    assert!(s.contains("# sbatch --parsable --array=0-1000%7 "), "{s}");
    assert!(s.contains("# sbatch --parsable --array=0-498%7 "), "{s}");
    assert_eq!(s.matches("#!/bin/bash").count(), 2);
    for line in [
        "#SBATCH --job-name=tiny",
        "#SBATCH --partition=debug",
        "#SBATCH --time=1:00:00",
        "#SBATCH --signal=B:USR1@120",
        "#SBATCH --exclusive",
        "worker --job \"$RUN.job\" --result \"$RUN.result\"",
    ] {
        assert!(s.contains(line), "{line}");
    }
    assert!(!db.exists(), "a dry run creates no database");
    assert!(!d.path("s.db.spool").exists(), "a dry run writes no spool");
}

#[test]
fn bad_slurm_options_are_one_line_naming_the_key_with_status_2() {
    let d = Dir::new();
    let db = d.path("s.db");
    for (name, slurm, flags, expect) in [
        (
            "unknown key",
            "[slurm]\npartitoin = \"x\"",
            vec![],
            "key `slurm.partitoin`: unknown key",
        ),
        (
            "hint",
            "[slurm]\npartitoin = \"x\"",
            vec![],
            "did you mean `partition`?",
        ),
        (
            "bad time",
            "[slurm]\ntime = \"2h\"",
            vec![],
            "key `slurm.time`: `2h` is not a Slurm time",
        ),
        (
            "wrong type",
            "[slurm]\nmax_running = \"2\"",
            vec![],
            "key `slurm.max_running`: must be an integer",
        ),
        (
            "not a table",
            "slurm = 3",
            vec![],
            "key `slurm`: must be a table",
        ),
        (
            "bad flag",
            "",
            vec!["--mem", "lots"],
            "option `--mem`: `lots` is not a memory size",
        ),
        (
            "bad extra",
            "",
            vec!["--sbatch", "exclusive"],
            "option `--sbatch`: `exclusive` must be one sbatch option",
        ),
    ] {
        let file = d.write(
            &format!("{}.toml", name.replace(' ', "_")),
            &tiny(20.0, &[5], slurm),
        );
        for backend in ["slurm", "local"] {
            let out = study()
                .args(["submit", "--backend", backend, "--db"])
                .arg(&db)
                .args(&flags)
                .arg(&file)
                .output()
                .unwrap();
            let err = String::from_utf8_lossy(&out.stderr);
            assert_eq!(out.status.code(), Some(2), "{name} ({backend}): {err}");
            assert_eq!(err.trim_end().lines().count(), 1, "{name}: {err}");
            assert!(err.contains(expect), "{name}: {err}");
            if flags.is_empty() {
                assert!(err.contains(&file.display().to_string()), "{name}: {err}");
            }
        }
    }
    // A spool that cannot be written is found before the database is touched.
    let file = d.write("ok.toml", &tiny(20.0, &[5], ""));
    let out = study()
        .args([
            "submit",
            "--backend",
            "slurm",
            "--spool",
            "/proc/no-spool-here",
            "--db",
        ])
        .arg(&db)
        .arg(&file)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert_eq!(err.trim_end().lines().count(), 1, "{err}");
    assert!(err.contains("/proc/no-spool-here"), "{err}");
    assert!(!db.exists(), "bad input created the database");
}

#[test]
fn the_workers_file_mode_writes_its_result_atomically_and_checkpoints_on_sigterm() {
    let d = Dir::new();
    let spec = |duration: f64| {
        serde_json::json!({
            "schema_version": 1,
            "run_id": "r1",
            "attempt": 1,
            "checkpoint": d.path("r1.ckpt"),
            "spec": {
                "system": {"n_total": 60, "n_b": 5, "width": 10.0},
                "run": {"seed": 3, "warmup": 10.0, "duration": duration, "checkpoint_every": 20.0},
                "observables": {"profiles": {"bin": 1.0}}
            }
        })
        .to_string()
    };
    // A short job: the result file holds the result message; stdout is a log.
    let job = d.write("r1.job", &spec(30.0));
    let out = study()
        .arg("worker")
        .arg("--job")
        .arg(&job)
        .arg("--result")
        .arg(d.path("r1.result"))
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", text(&out));
    let result: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(d.path("r1.result")).unwrap()).unwrap();
    assert_eq!(result["type"], "result");
    assert!(result["results"]["scalars"]["z_a"]["value"].is_number());
    assert!(String::from_utf8_lossy(&out.stdout).contains("\"type\":\"started\""));
    assert!(!String::from_utf8_lossy(&out.stdout).contains("\"type\":\"result\""));
    let leftovers: Vec<_> = std::fs::read_dir(d.dir.path())
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|n| n.contains(".tmp."))
        .collect();
    assert!(leftovers.is_empty(), "{leftovers:?}");
    // A long job stopped by SIGTERM: a checkpoint, no result, exit status 130; run again,
    // it resumes from the checkpoint.
    std::fs::remove_file(d.path("r1.ckpt")).unwrap();
    let job = d.write("r2.job", &spec(1.0e6));
    let mut child = std::process::Command::new(assert_cmd::cargo::cargo_bin("study"))
        .arg("worker")
        .arg("--job")
        .arg(&job)
        .arg("--result")
        .arg(d.path("r2.result"))
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    wait_for("a checkpoint", Duration::from_secs(60), || {
        d.path("r1.ckpt").exists()
    });
    std::process::Command::new("kill")
        .args(["-TERM", &child.id().to_string()])
        .status()
        .unwrap();
    let status = child.wait().unwrap();
    assert_eq!(status.code(), Some(130));
    let mut err = String::new();
    std::io::Read::read_to_string(child.stderr.as_mut().unwrap(), &mut err).unwrap();
    assert!(!d.path("r2.result").exists());
    // "... stopped by a signal at t = T; checkpoint written": continue from T for 20 more.
    let t: f64 = err
        .split("stopped by a signal at t = ")
        .nth(1)
        .and_then(|rest| rest.split(';').next())
        .and_then(|t| t.parse().ok())
        .unwrap_or_else(|| panic!("{err}"));
    let out = study()
        .arg("worker")
        .arg("--job")
        .arg(d.write("r3.job", &spec(t - 10.0 + 20.0)))
        .arg("--result")
        .arg(d.path("r3.result"))
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", text(&out));
    let log = String::from_utf8_lossy(&out.stdout);
    assert!(
        log.contains(&format!("\"resumed_from\":{t:?}")),
        "{t}: {log}"
    );
    assert!(d.path("r3.result").exists());
}
