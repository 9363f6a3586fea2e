//! The Slurm parts of `study status`, `study collect` and `study cancel`.

use super::Spool;
use super::collect::{Collected, collect_study, ingest_file, plural, sql};
use super::queue::{self, ArrayView};
use super::store::{self, Ending};
use crate::db;
use crate::error::Failure;
use rusqlite::Connection;
use std::collections::BTreeMap;
use std::path::Path;
use std::time::{Duration, Instant};

/// How long `study cancel` waits for cancelled tasks to stop.
const CANCEL_WAIT: Duration = Duration::from_secs(30);

/// For `study status`: collects the named studies that have runs held by Slurm. Problems
/// (a read-only database, an unreachable controller) are returned as warnings, never as
/// errors: status still shows what the database knows.
pub fn collect_for_status(
    db_path: &Path,
    ro: &Connection,
    names: &[String],
) -> (BTreeMap<String, Collected>, Vec<String>) {
    let mut out = BTreeMap::new();
    let mut warnings = Vec::new();
    if !store::has_slurm_schema(ro).unwrap_or(false) {
        return (out, warnings);
    }
    let wanted: Vec<&String> = names
        .iter()
        .filter(|n| store::held(ro, n).is_ok_and(|h| !h.is_empty()))
        .collect();
    if wanted.is_empty() {
        return (out, warnings);
    }
    let mut conn = match db::open(db_path) {
        Ok(c) => c,
        Err(e) => {
            warnings.push(format!("cannot collect Slurm results: {e}"));
            return (out, warnings);
        }
    };
    for name in wanted {
        match collect_study(&mut conn, db_path, name) {
            Ok(c) => {
                warnings.extend(c.warnings.iter().map(|w| format!("{name}: {w}")));
                out.insert(name.clone(), c);
            }
            Err(e) => warnings.push(format!("{name}: collecting Slurm results: {e}")),
        }
    }
    (out, warnings)
}

/// `study collect [NAME]`: collects the study (or every study with runs in Slurm) and prints
/// what changed and each array's queue states.
pub fn collect_command(db_path: &Path, name: Option<&str>) -> Result<(), Failure> {
    let ro = db::open_read_only(db_path)?;
    if let Some(n) = name {
        db::require_study(&ro, db_path, n)?;
    }
    let names: Vec<String> = match name {
        Some(n) => vec![n.to_string()],
        None if store::has_slurm_schema(&ro).map_err(sql(db_path))? => {
            store::studies_with_held_runs(&ro).map_err(sql(db_path))?
        }
        None => Vec::new(),
    };
    drop(ro);
    if names.is_empty() {
        println!("no runs in Slurm");
        return Ok(());
    }
    let mut conn = db::open(db_path)?;
    for n in &names {
        let c = collect_study(&mut conn, db_path, n)?;
        let left = store::held(&conn, n).map_err(sql(db_path))?.len();
        println!(
            "study {n}: {}; {} still in Slurm",
            c.summary(),
            plural(left, "run")
        );
        for line in c.array_lines() {
            println!("  {line}");
        }
        for (run, why) in &c.failed {
            println!("  failed attempt {run}: {why}");
        }
        for w in &c.warnings {
            eprintln!("warning: {w}");
        }
    }
    Ok(())
}

/// `study cancel NAME`, Slurm part: scancels the tasks of the study's held runs (whole arrays
/// when they are the study's own), waits for them to stop, stores any result that made it,
/// and returns the other runs to pending. `None` if the study has no run in Slurm.
pub fn cancel(db_path: &Path, name: &str) -> Result<Option<String>, Failure> {
    let mut conn = db::open(db_path)?;
    let held = store::held(&conn, name).map_err(sql(db_path))?;
    if held.is_empty() {
        return Ok(None);
    }
    let mut by_job: BTreeMap<String, Vec<u32>> = BTreeMap::new();
    for h in &held {
        if let (Some(j), Some(t)) = (&h.job, h.task) {
            by_job.entry(j.clone()).or_default().push(t);
        }
    }
    let mut targets = Vec::new();
    for (job, tasks) in &by_job {
        if store::array_study(&conn, job)
            .map_err(sql(db_path))?
            .as_deref()
            == Some(name)
        {
            targets.push(job.clone());
        } else {
            targets.extend(tasks.iter().map(|t| format!("{job}_{t}")));
        }
    }
    if !targets.is_empty() {
        queue::scancel(&targets).map_err(Failure::Runtime)?;
    }
    // Wait until none of the tasks runs any more (each worker checkpoints on SIGTERM).
    let start = Instant::now();
    let mut still = 0;
    while start.elapsed() < CANCEL_WAIT {
        still = by_job
            .iter()
            .map(|(job, tasks)| match queue::query_array(job) {
                ArrayView::Known(map) => tasks
                    .iter()
                    .filter(|t| map.get(t).is_some_and(|x| queue::is_active(&x.state)))
                    .count(),
                ArrayView::Unknown => 0,
                ArrayView::Failed(_) => tasks.len(),
            })
            .sum();
        if still == 0 {
            break;
        }
        std::thread::sleep(Duration::from_millis(300));
    }
    let (mut pending, mut stored) = (0, 0);
    for h in &held {
        if let Some(dir) = &h.spool {
            let spool = Spool { dir: dir.clone() };
            if spool.result(&h.id).exists()
                && ingest_file(&mut conn, db_path, &spool, &h.id, Some(h))?.is_stored()
            {
                stored += 1;
                continue;
            }
        }
        let ending = Ending::Interrupted {
            outcome: "cancelled",
            error: "cancelled with study cancel".into(),
            exit_code: None,
        };
        if store::end(&mut conn, &h.id, h.attempt_row, &ending)
            .map_err(sql(db_path))?
            .is_some()
        {
            pending += 1;
        }
    }
    Ok(Some(format!(
        "cancelled {} of {name} (array{} {}): {} pending again{}{}",
        plural(held.len(), "Slurm task"),
        if by_job.len() == 1 { "" } else { "s" },
        by_job.keys().cloned().collect::<Vec<_>>().join(", "),
        plural(pending, "run"),
        if stored > 0 {
            format!(", {stored} finished first and were collected")
        } else {
            String::new()
        },
        if still > 0 {
            format!(
                " ({still} tasks had not stopped after {} s)",
                CANCEL_WAIT.as_secs()
            )
        } else {
            String::new()
        }
    )))
}
