-- no-transaction
-- Detection studies as jobs (issues 18 and 21): a study is a job of kind `study` that fans out
-- into one draw job per draw (kind `study`, `parent_job_id` the study's job), which any worker
-- with a simulator slot takes. SQLite cannot change a CHECK constraint in place, so `jobs` is
-- rebuilt with `study` among its kinds (SQLite's documented procedure: foreign keys off, a new
-- table, the rows copied, the old one dropped, the new one renamed; the runs, regressions and
-- child jobs that reference `jobs (id)` keep their ids). Not in sqlx's transaction (foreign keys
-- cannot be switched off inside one): its own.
PRAGMA foreign_keys = OFF;
BEGIN;
CREATE TABLE jobs_new (
    id              INTEGER PRIMARY KEY AUTOINCREMENT,
    state           TEXT    NOT NULL CONSTRAINT jobs_state_check
                        CHECK (state IN ('queued', 'running', 'succeeded', 'failed', 'cancelled', 'interrupted')),
    priority        INTEGER NOT NULL DEFAULT 0,
    spec_json       TEXT    NOT NULL,
    specimen_id     INTEGER REFERENCES specimens (id),
    bench_id        INTEGER NOT NULL REFERENCES benches (id),
    baseline_kind   TEXT    NOT NULL CONSTRAINT jobs_baseline_check
                        CHECK (baseline_kind IN ('rigid_twin', 'run', 'specimen_baseline')),
    baseline_run_id INTEGER,
    attempts        INTEGER NOT NULL DEFAULT 0,
    interruptions   INTEGER NOT NULL DEFAULT 0,
    progress        REAL    NOT NULL DEFAULT 0,
    error           TEXT,
    verdict         TEXT,
    run_id          INTEGER,
    created_at_ms   INTEGER NOT NULL,
    started_at_ms   INTEGER,
    finished_at_ms  INTEGER,
    kind            TEXT    NOT NULL DEFAULT 'simulation'
                        CONSTRAINT jobs_kind_check CHECK (kind IN ('simulation', 'regression', 'study')),
    end_reason      TEXT    CONSTRAINT jobs_end_reason_check
                        CHECK (end_reason IN ('completed', 'cancel', 'estop', 'abort_limit', 'bench_abort', 'link_loss', 'interrupted', 'error')),
    end_run_time_s  REAL,
    name            TEXT    CONSTRAINT jobs_name_length CHECK (name IS NULL OR length(name) BETWEEN 1 AND 100),
    notes           TEXT    CONSTRAINT jobs_notes_length CHECK (notes IS NULL OR length(notes) BETWEEN 1 AND 4000),
    operator        TEXT    CONSTRAINT jobs_operator_length CHECK (operator IS NULL OR length(operator) BETWEEN 1 AND 100),
    worker_id       TEXT,
    lease_until_ms  INTEGER,
    cancel_requested_ms INTEGER,
    parent_job_id   INTEGER REFERENCES jobs (id)
);
INSERT INTO jobs_new (id, state, priority, spec_json, specimen_id, bench_id, baseline_kind, baseline_run_id, attempts,
    interruptions, progress, error, verdict, run_id, created_at_ms, started_at_ms, finished_at_ms, kind, end_reason,
    end_run_time_s, name, notes, operator, worker_id, lease_until_ms, cancel_requested_ms, parent_job_id)
SELECT id, state, priority, spec_json, specimen_id, bench_id, baseline_kind, baseline_run_id, attempts,
    interruptions, progress, error, verdict, run_id, created_at_ms, started_at_ms, finished_at_ms, kind, end_reason,
    end_run_time_s, name, notes, operator, worker_id, lease_until_ms, cancel_requested_ms, parent_job_id FROM jobs;
-- The id sequence carries over (an id is never used twice, even that of a deleted job).
INSERT INTO sqlite_sequence (name, seq) SELECT 'jobs_new', seq FROM sqlite_sequence
    WHERE name = 'jobs' AND NOT EXISTS (SELECT 1 FROM sqlite_sequence WHERE name = 'jobs_new');
UPDATE sqlite_sequence SET seq = max(seq, coalesce((SELECT seq FROM sqlite_sequence WHERE name = 'jobs'), 0)) WHERE name = 'jobs_new';
DROP TABLE jobs;
ALTER TABLE jobs_new RENAME TO jobs;
CREATE INDEX jobs_state_id ON jobs (state, id);
CREATE INDEX jobs_parent ON jobs (parent_job_id);

-- A study: one per study job, with its spec (every default filled in) and seed, so that its
-- draws, wherever they run, draw the same cases as `hexbench study` with that spec and seed.
CREATE TABLE studies (
    id               INTEGER PRIMARY KEY AUTOINCREMENT,
    job_id           INTEGER NOT NULL CONSTRAINT studies_job_unique UNIQUE REFERENCES jobs (id) ON DELETE CASCADE,
    software_version TEXT    NOT NULL,
    spec_json        TEXT    NOT NULL,
    seed             TEXT    NOT NULL, -- u64, in decimal
    draws_total      INTEGER NOT NULL CONSTRAINT studies_draws_positive CHECK (draws_total > 0),
    created_at_ms    INTEGER NOT NULL
);

-- One row per draw of a study, written with its draw job's end.
CREATE TABLE study_draws (
    study_id     INTEGER NOT NULL REFERENCES studies (id) ON DELETE CASCADE,
    idx          INTEGER NOT NULL, -- the draw's index (its random stream)
    job_id       INTEGER,          -- the draw job that ran it
    result_json  TEXT,             -- what became of the draw; NULL: every attempt was refused (infeasible)
    refused_json TEXT    NOT NULL, -- JSON array: the attempts the job validation refused, with why
    PRIMARY KEY (study_id, idx)
);
COMMIT;
PRAGMA foreign_keys = ON;
