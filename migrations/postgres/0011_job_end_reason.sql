-- Why a job ended (`EndReason` in server/src/job.rs: completed, cancel, estop, abort_limit,
-- bench_abort, link_loss, interrupted, error) and the time in its run when it did (s from the
-- run's first sample; NULL without a run). NULL for jobs that ended before this migration.
ALTER TABLE jobs ADD COLUMN end_reason TEXT CONSTRAINT jobs_end_reason_check
    CHECK (end_reason IN ('completed', 'cancel', 'estop', 'abort_limit', 'bench_abort', 'link_loss', 'interrupted', 'error'));
ALTER TABLE jobs ADD COLUMN end_run_time_s DOUBLE PRECISION;
