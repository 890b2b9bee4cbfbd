-- Cancelling across instances (issue 21): a cancel that reaches an instance other than the
-- one running the job is written here (ms since the epoch); the running worker polls its jobs
-- and stops the run, as a local cancel would. A job whose worker died with a cancel requested
-- ends `cancelled` instead of resuming. NULL when no cancel was asked for (and on a job's
-- claim, which clears it).
ALTER TABLE jobs ADD COLUMN cancel_requested_ms BIGINT;
