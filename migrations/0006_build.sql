-- Which build of the recorded commit ran each run: "plain build", "PGO build"
-- (scripts/pgo-build.sh) or "instrumented build" (its training step), as `study --version`
-- words it. Builds give the same results at different speeds, so this says how to read a
-- run's wall_s and cpu_s:
--   SELECT build, count(*), sum(cpu_s) / 3600 AS core_hours FROM runs GROUP BY build;
-- From this version on, git_commit and build are those the worker that ran the run
-- reported; before, git_commit was that of the binary that stored the result (for a Slurm
-- run, whichever `study` collected it). NULL for runs finished before this column.
ALTER TABLE runs ADD COLUMN build TEXT;
