-- Free-text notes on a job and who ran it (`POST /api/jobs` `notes`, `operator`; editable by
-- `PATCH /api/jobs/{id}`), shown on the run page and in its printable report, and searched by
-- `GET /api/jobs?q=`. NULL when not given.
ALTER TABLE jobs ADD COLUMN notes TEXT CONSTRAINT jobs_notes_length CHECK (notes IS NULL OR length(notes) BETWEEN 1 AND 4000);
ALTER TABLE jobs ADD COLUMN operator TEXT CONSTRAINT jobs_operator_length CHECK (operator IS NULL OR length(operator) BETWEEN 1 AND 100);
