-- Where a local run's next attempt starts: the simulated time of the last checkpoint its
-- worker reported (`checkpoint` and `started` messages), or 0 if it has none. A heartbeat
-- keeps simulated_time at the worker's progress, which can be up to one checkpoint_every
-- past this; when an attempt ends without results (a crash, Ctrl-C, cancel) or its
-- orchestrator is found gone, simulated_time goes back to resume_time, so that `study status`
-- and the dry runs' estimates count only work that a resume keeps. NULL for runs that no
-- local attempt has claimed since this column (and for Slurm runs, whose progress the
-- database does not follow).
ALTER TABLE runs ADD COLUMN resume_time REAL;
