-- Job claiming with a lease (issue 21): the worker (a `hexbench serve` instance, by its
-- `--worker-id`) running a job, and until when its lease holds (ms since the epoch). A worker
-- renews the leases of its running jobs; a job whose lease ran out is another worker's to resume
-- (or fails after its retries). NULL for jobs not running, and on SQLite (one instance per file).
ALTER TABLE jobs ADD COLUMN worker_id TEXT;
ALTER TABLE jobs ADD COLUMN lease_until_ms INTEGER;
