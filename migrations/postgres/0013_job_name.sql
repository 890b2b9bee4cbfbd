-- An optional name a job was submitted with (`POST /api/jobs` `name`, 1..=100 characters), shown
-- in the job list so jobs of one spec can be told apart. NULL for unnamed jobs.
ALTER TABLE jobs ADD COLUMN name TEXT CONSTRAINT jobs_name_length CHECK (name IS NULL OR length(name) BETWEEN 1 AND 100);
