//! The Slurm backend's writes to the run database (migrations/0003_slurm.sql), each one short
//! `BEGIN IMMEDIATE` transaction that re-checks the run's state, so that two collectors
//! running at once (a `status` in one terminal, a `collect` in another) never apply an event
//! twice.

use crate::db::{self, Provenance};
use engine::results::Results;
use rusqlite::{Connection, OptionalExtension, TransactionBehavior, params};
use std::path::PathBuf;

/// Attempts held against a run (failures) before it is marked failed, as locally.
pub const MAX_ATTEMPTS: i64 = 3;

/// A run handed to Slurm and not yet collected (state `running`, backend `slurm`).
#[derive(Debug, Clone)]
pub struct Held {
    pub id: String,
    /// The retry counter (attempts held against the run).
    pub attempts: i64,
    /// The attempts row of the current attempt.
    pub attempt_row: i64,
    pub job: Option<String>,
    pub task: Option<u32>,
    /// Last observed queue state, and since when.
    pub state: Option<String>,
    pub since: f64,
    pub restarts: u32,
    pub spool: Option<PathBuf>,
}

/// Whether the database has the Slurm columns (schema version 3 or later).
pub fn has_slurm_schema(conn: &Connection) -> rusqlite::Result<bool> {
    let v: i64 = conn.query_row("PRAGMA user_version", [], |r| r.get(0))?;
    Ok(v >= 3)
}

/// The study's runs held by Slurm, in array and task order.
pub fn held(conn: &Connection, study: &str) -> rusqlite::Result<Vec<Held>> {
    let mut q = conn.prepare_cached(
        "SELECT r.id, r.attempts, coalesce(r.slurm_attempt, 0), r.slurm_job, r.slurm_task,
                r.slurm_state, coalesce(r.slurm_since, r.started, 0), r.slurm_restarts, a.spool
         FROM runs r JOIN study_runs s ON s.run_id = r.id
         LEFT JOIN slurm_arrays a ON a.job = r.slurm_job
         WHERE s.study = ?1 AND r.state = 'running' AND r.backend = 'slurm'
         ORDER BY r.slurm_job, r.slurm_task",
    )?;
    let rows = q.query_map([study], |r| {
        Ok(Held {
            id: r.get(0)?,
            attempts: r.get(1)?,
            attempt_row: r.get(2)?,
            job: r.get(3)?,
            task: r.get::<_, Option<i64>>(4)?.map(|t| t as u32),
            state: r.get(5)?,
            since: r.get(6)?,
            restarts: r.get::<_, i64>(7)? as u32,
            spool: r.get::<_, Option<String>>(8)?.map(PathBuf::from),
        })
    })?;
    rows.collect()
}

/// Studies with runs held by Slurm.
pub fn studies_with_held_runs(conn: &Connection) -> rusqlite::Result<Vec<String>> {
    let mut q = conn.prepare(
        "SELECT DISTINCT s.study FROM runs r JOIN study_runs s ON s.run_id = r.id
         WHERE r.state = 'running' AND r.backend = 'slurm' ORDER BY 1",
    )?;
    let rows = q.query_map([], |r| r.get(0))?;
    rows.collect()
}

/// A claimed run: its retry counter (the job's `attempt`) and its attempts row.
#[derive(Debug, Clone)]
pub struct Claimed {
    pub id: String,
    pub attempt: i64,
    pub attempt_row: i64,
}

/// Marks pending runs as running under Slurm, not yet submitted (`SUBMITTING`), each with
/// a new attempts row. Runs no longer pending are left out. One transaction.
pub fn claim(conn: &mut Connection, ids: &[String]) -> rusqlite::Result<Vec<Claimed>> {
    let tx = conn.transaction_with_behavior(TransactionBehavior::Immediate)?;
    let t = db::now();
    let mut out = Vec::new();
    for id in ids {
        let row: i64 = tx.query_row(
            "SELECT coalesce(max(attempt), 0) + 1 FROM attempts WHERE run_id = ?1",
            [id],
            |r| r.get(0),
        )?;
        let changed = tx.execute(
            "UPDATE runs SET state = 'running', backend = 'slurm', attempts = attempts + 1,
                 slurm_job = NULL, slurm_task = NULL, slurm_state = 'SUBMITTING', slurm_since = ?2,
                 slurm_restarts = 0, slurm_attempt = ?3, host = NULL, pid = NULL,
                 owner_pid = NULL, heartbeat = NULL, started = ?2, last_error = NULL
             WHERE id = ?1 AND state = 'pending'",
            params![id, t, row],
        )?;
        if changed == 0 {
            continue;
        }
        let attempt: i64 = tx.query_row("SELECT attempts FROM runs WHERE id = ?1", [id], |r| {
            r.get(0)
        })?;
        tx.execute(
            "INSERT OR REPLACE INTO attempts (run_id, attempt, started) VALUES (?1, ?2, ?3)",
            params![id, row, t],
        )?;
        out.push(Claimed {
            id: id.clone(),
            attempt,
            attempt_row: row,
        });
    }
    tx.commit()?;
    Ok(out)
}

/// Undoes [`claim`] after `sbatch` refused the array: the runs are pending again as before.
pub fn unclaim(conn: &mut Connection, claimed: &[Claimed]) -> rusqlite::Result<()> {
    let tx = conn.transaction_with_behavior(TransactionBehavior::Immediate)?;
    for c in claimed {
        tx.execute(
            "UPDATE runs SET state = 'pending', attempts = max(attempts - 1, 0),
                 slurm_state = NULL, slurm_attempt = NULL
             WHERE id = ?1 AND state = 'running' AND backend = 'slurm' AND slurm_attempt = ?2",
            params![c.id, c.attempt_row],
        )?;
        tx.execute(
            "DELETE FROM attempts WHERE run_id = ?1 AND attempt = ?2",
            params![c.id, c.attempt_row],
        )?;
    }
    tx.commit()
}

/// A submitted array, as recorded.
pub struct ArrayRow<'a> {
    pub job: &'a str,
    pub cluster: Option<&'a str>,
    pub study: &'a str,
    pub spool: &'a str,
    pub script: &'a str,
    pub throttle: u32,
}

/// Records a submitted array and the job and task index of each of its runs (task i is
/// `claimed[i]`). One transaction.
pub fn record_array(
    conn: &mut Connection,
    array: &ArrayRow,
    claimed: &[Claimed],
) -> rusqlite::Result<()> {
    let tx = conn.transaction_with_behavior(TransactionBehavior::Immediate)?;
    let t = db::now();
    tx.execute(
        "INSERT OR REPLACE INTO slurm_arrays
             (job, cluster, study, spool, script, tasks, throttle, submitted)
         VALUES (?1, ?2, ?3, ?4, ?5, ?6, ?7, ?8)",
        params![
            array.job,
            array.cluster,
            array.study,
            array.spool,
            array.script,
            claimed.len() as i64,
            array.throttle,
            t
        ],
    )?;
    for (task, c) in claimed.iter().enumerate() {
        tx.execute(
            "UPDATE runs SET slurm_job = ?2, slurm_task = ?3, slurm_state = 'PENDING',
                 slurm_since = ?4
             WHERE id = ?1 AND slurm_attempt = ?5",
            params![c.id, array.job, task as i64, t, c.attempt_row],
        )?;
        tx.execute(
            "UPDATE attempts SET slurm_job = ?3, slurm_task = ?4 WHERE run_id = ?1 AND attempt = ?2",
            params![c.id, c.attempt_row, array.job, task as i64],
        )?;
    }
    tx.commit()
}

/// Records the queue state a held run's task was seen in (and its host once it runs); the
/// time is kept from when the state was first seen.
pub fn observe(
    conn: &Connection,
    held: &Held,
    state: &str,
    host: Option<&str>,
) -> rusqlite::Result<()> {
    if held.state.as_deref() != Some(state) {
        conn.execute(
            "UPDATE runs SET slurm_state = ?2, slurm_since = ?3 WHERE id = ?1
                 AND state = 'running' AND backend = 'slurm' AND slurm_attempt = ?4",
            params![held.id, state, db::now(), held.attempt_row],
        )?;
    }
    if let Some(h) = host {
        conn.execute(
            "UPDATE runs SET host = ?2 WHERE id = ?1 AND slurm_attempt = ?3
                 AND host IS NOT ?2",
            params![held.id, h, held.attempt_row],
        )?;
        conn.execute(
            "UPDATE attempts SET host = ?3 WHERE run_id = ?1 AND attempt = ?2 AND host IS NOT ?3",
            params![held.id, held.attempt_row, h],
        )?;
    }
    Ok(())
}

/// Slurm requeued the task (its restart count rose to `restarts`): the attempt is closed as
/// `requeued` and the next one opened on the same task; the retry counter is unchanged.
pub fn requeued(conn: &mut Connection, held: &Held, restarts: u32) -> rusqlite::Result<bool> {
    let tx = conn.transaction_with_behavior(TransactionBehavior::Immediate)?;
    let t = db::now();
    let next = held.attempt_row + 1;
    let changed = tx.execute(
        "UPDATE runs SET slurm_restarts = ?2, slurm_attempt = ?3, started = ?4
         WHERE id = ?1 AND state = 'running' AND backend = 'slurm' AND slurm_attempt = ?5
             AND slurm_restarts < ?2",
        params![held.id, restarts, next, t, held.attempt_row],
    )?;
    if changed == 0 {
        return Ok(false);
    }
    tx.execute(
        "UPDATE attempts SET ended = ?3, outcome = 'requeued', error = ?4
         WHERE run_id = ?1 AND attempt = ?2",
        params![
            held.id,
            held.attempt_row,
            t,
            format!("requeued by Slurm (restart {restarts})")
        ],
    )?;
    tx.execute(
        "INSERT OR REPLACE INTO attempts (run_id, attempt, started, slurm_job, slurm_task)
         VALUES (?1, ?2, ?3, ?4, ?5)",
        params![held.id, next, t, held.job, held.task],
    )?;
    tx.commit()?;
    Ok(true)
}

/// How a Slurm attempt ended without results.
#[derive(Debug, Clone)]
pub enum Ending {
    /// The work failed (non-zero exit, an error result, time or memory limit): held against
    /// the run, which is retried (pending) until [`MAX_ATTEMPTS`], then failed.
    Failed {
        outcome: &'static str,
        error: String,
        exit_code: Option<String>,
    },
    /// Stopped from outside (cancelled, node failure, preempted, lost): back to pending,
    /// not held against the run.
    Interrupted {
        outcome: &'static str,
        error: String,
        exit_code: Option<String>,
    },
}

/// Closes the current attempt of a held run; returns the run's new state, or `None` if the
/// run had moved on already (another collector got there first).
pub fn end(
    conn: &mut Connection,
    id: &str,
    attempt_row: i64,
    ending: &Ending,
) -> rusqlite::Result<Option<&'static str>> {
    let tx = conn.transaction_with_behavior(TransactionBehavior::Immediate)?;
    let attempts: Option<i64> = tx
        .query_row(
            "SELECT attempts FROM runs WHERE id = ?1 AND state = 'running' AND backend = 'slurm'
                 AND slurm_attempt = ?2",
            params![id, attempt_row],
            |r| r.get(0),
        )
        .optional()?;
    let Some(attempts) = attempts else {
        return Ok(None);
    };
    let t = db::now();
    let (state, outcome, error, exit_code) = match ending {
        Ending::Failed {
            outcome,
            error,
            exit_code,
        } => {
            let state = if attempts >= MAX_ATTEMPTS {
                "failed"
            } else {
                "pending"
            };
            tx.execute(
                "UPDATE runs SET state = ?2, last_error = ?3, slurm_state = ?4, slurm_since = ?5
                 WHERE id = ?1",
                params![id, state, error, outcome.to_uppercase(), t],
            )?;
            (state, outcome, error, exit_code)
        }
        Ending::Interrupted {
            outcome,
            error,
            exit_code,
        } => {
            tx.execute(
                "UPDATE runs SET state = 'pending', attempts = max(attempts - 1, 0),
                     slurm_state = ?2, slurm_since = ?3
                 WHERE id = ?1",
                params![id, outcome.to_uppercase(), t],
            )?;
            ("pending", outcome, error, exit_code)
        }
    };
    tx.execute(
        "UPDATE attempts SET ended = ?3, outcome = ?4, error = ?5, exit_code = ?6
         WHERE run_id = ?1 AND attempt = ?2",
        params![id, attempt_row, t, outcome, error, exit_code],
    )?;
    tx.commit()?;
    Ok(Some(state))
}

/// What became of a result file.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Ingested {
    /// Stored: the run is done.
    Stored,
    /// The run was done already (this result was stored before): nothing written.
    AlreadyDone,
}

/// Stores a result read from the spool: `db::finish` in one transaction with the check that
/// the run is not done already, so a result is never stored twice.
pub fn ingest(
    conn: &mut Connection,
    id: &str,
    results: &Results,
    prov: &Provenance,
) -> rusqlite::Result<Ingested> {
    let tx = conn.transaction_with_behavior(TransactionBehavior::Immediate)?;
    let row: Option<(String, Option<i64>)> = tx
        .query_row(
            "SELECT state, slurm_attempt FROM runs WHERE id = ?1",
            [id],
            |r| Ok((r.get(0)?, r.get(1)?)),
        )
        .optional()?;
    let Some((state, attempt_row)) = row else {
        return Ok(Ingested::AlreadyDone);
    };
    if state == "done" {
        return Ok(Ingested::AlreadyDone);
    }
    db::finish_in(&tx, id, attempt_row.unwrap_or(0), results, prov)?;
    tx.execute(
        "UPDATE runs SET slurm_state = 'COMPLETED', slurm_since = ?2 WHERE id = ?1",
        params![id, db::now()],
    )?;
    tx.commit()?;
    Ok(Ingested::Stored)
}

/// The arrays of a study with runs held by them: (job, spool, tasks, throttle).
pub fn arrays(conn: &Connection, study: &str) -> rusqlite::Result<Vec<(String, String, i64, i64)>> {
    let mut q = conn.prepare_cached(
        "SELECT a.job, a.spool, a.tasks, a.throttle FROM slurm_arrays a
         WHERE a.job IN (SELECT r.slurm_job FROM runs r JOIN study_runs s ON s.run_id = r.id
                         WHERE s.study = ?1 AND r.state = 'running' AND r.backend = 'slurm')
         ORDER BY CAST(a.job AS INTEGER)",
    )?;
    let rows = q.query_map([study], |r| {
        Ok((r.get(0)?, r.get(1)?, r.get(2)?, r.get(3)?))
    })?;
    rows.collect()
}

/// The study an array was submitted for.
pub fn array_study(conn: &Connection, job: &str) -> rusqlite::Result<Option<String>> {
    conn.query_row(
        "SELECT study FROM slurm_arrays WHERE job = ?1",
        [job],
        |r| r.get(0),
    )
    .optional()
}
