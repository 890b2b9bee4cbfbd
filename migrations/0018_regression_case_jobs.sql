-- A regression fans out into one job per case (issue 21): any worker with a simulator slot, on
-- any instance sharing the database, takes a case. A case job is a `regression` job whose
-- `parent_job_id` is its regression's job; the regression's own job (parent_job_id NULL) is never
-- run by a worker: it ends when its last case job ends. The case result names the job that ran it.
ALTER TABLE jobs ADD COLUMN parent_job_id INTEGER REFERENCES jobs (id);
CREATE INDEX jobs_parent ON jobs (parent_job_id);
ALTER TABLE regression_cases ADD COLUMN job_id INTEGER;
