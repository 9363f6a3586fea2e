//! What a local sweep has simulated of what it set out to, in time units, for its progress
//! bar's ETA. Each run counts from the time its sweep found it at (its checkpoint, 0 for a
//! new run) to its end (warm-up + duration); the heartbeats advance it. An ETA from this
//! follows the simulation from the first heartbeats, where one counted in whole runs waits
//! for the first run to end (the first runs of a study end together, one per worker).
//!
//! Work done never goes down: an attempt that is lost after its checkpoint adds what it had
//! done past it to the work to do (the bar grows longer rather than going back, and its rate
//! stays the one measured).

use std::collections::HashMap;

/// A run's part of the sweep, in simulated time.
#[derive(Debug, Clone, Copy)]
struct Span {
    /// Where the sweep found it, and its end.
    start: f64,
    end: f64,
    /// The time its current attempt has reached, and where another attempt would start
    /// (its last checkpoint).
    reached: f64,
    resume: f64,
    /// Simulated time done by attempts lost past their checkpoint: done, and to do again.
    lost: f64,
}

impl Span {
    fn clamp(&self, t: f64) -> f64 {
        t.clamp(self.start, self.end)
    }
}

/// The simulated time of a sweep: what it set out to do and what it has done.
#[derive(Debug, Default)]
pub(crate) struct Work {
    runs: HashMap<String, Span>,
}

impl Work {
    /// A run to simulate from `start` (its checkpoint, or 0) to `end`.
    pub(crate) fn add(&mut self, id: &str, start: f64, end: f64) {
        let end = end.max(0.0);
        let start = start.clamp(0.0, end);
        let span = Span {
            start,
            end,
            reached: start,
            resume: start,
            lost: 0.0,
        };
        self.runs.insert(id.to_string(), span);
    }

    /// Another sweep claimed the run first: it is not this sweep's work.
    pub(crate) fn remove(&mut self, id: &str) {
        self.runs.remove(id);
    }

    /// Simulated time the sweep has to do: what it set out to, and what lost attempts did
    /// past their checkpoints.
    pub(crate) fn total(&self) -> f64 {
        self.runs.values().map(|s| s.end - s.start + s.lost).sum()
    }

    /// Simulated time done so far, lost attempts' included.
    pub(crate) fn done(&self) -> f64 {
        self.runs
            .values()
            .map(|s| s.reached - s.start + s.lost)
            .sum()
    }

    /// A heartbeat: the attempt is at `t`, and would resume from `resume_from`.
    pub(crate) fn reach(&mut self, id: &str, t: f64, resume_from: Option<f64>) {
        if let Some(s) = self.runs.get_mut(id) {
            s.reached = s.clamp(t);
            if let Some(r) = resume_from {
                s.resume = s.clamp(r);
            }
        }
    }

    /// The attempt ended without finishing (a crash to retry, an interruption): what it did
    /// after its last checkpoint is to do again. `resume_from` is the worker's last word on
    /// that checkpoint, if it said.
    pub(crate) fn back_to_checkpoint(&mut self, id: &str, resume_from: Option<f64>) {
        if let Some(s) = self.runs.get_mut(id) {
            if let Some(r) = resume_from {
                s.resume = s.clamp(r);
            }
            s.lost += (s.reached - s.resume).max(0.0);
            s.reached = s.resume;
        }
    }

    /// The run is over (done, or failed for good): nothing of it is left to do.
    pub(crate) fn finish(&mut self, id: &str) {
        if let Some(s) = self.runs.get_mut(id) {
            s.reached = s.end;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn work_follows_the_heartbeats_and_never_goes_back() {
        let mut w = Work::default();
        w.add("new", 0.0, 100.0);
        // Resumed from its checkpoint at 40: 60 units left.
        w.add("resumed", 40.0, 100.0);
        assert_eq!((w.done(), w.total()), (0.0, 160.0));
        w.reach("new", 30.0, Some(20.0));
        w.reach("resumed", 50.0, Some(40.0));
        assert_eq!(w.done(), 40.0);
        // A crash: back to the checkpoint at 20 (the worker's last word). The 10 units past
        // it were done and are to do again: done stays, the total grows.
        w.back_to_checkpoint("new", None);
        assert_eq!((w.done(), w.total()), (40.0, 170.0));
        // The retry resumes at 20; its first 10 units redo the lost ones.
        w.reach("new", 25.0, Some(20.0));
        assert_eq!(w.done(), 45.0);
        // The end of a run counts all of it (a run stopped early by its target error too).
        w.finish("resumed");
        assert_eq!(w.done(), 95.0);
        // Times outside a run's span are clamped; unknown runs are ignored.
        w.reach("new", 1e9, Some(-5.0));
        w.reach("other", 10.0, None);
        assert_eq!((w.done(), w.total()), (170.0, 170.0));
        // A run another sweep claimed first leaves the sweep's work.
        w.remove("resumed");
        assert_eq!((w.done(), w.total()), (110.0, 110.0));
    }
}
