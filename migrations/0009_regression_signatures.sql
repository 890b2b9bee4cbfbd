-- Issue 8: regression runs as a job kind, their results per case and software version, the
-- library of fault signatures and the matches of each stored finding against it.

-- Every job has a kind; the jobs before this migration are simulations.
ALTER TABLE jobs ADD COLUMN kind TEXT NOT NULL DEFAULT 'simulation'
    CONSTRAINT jobs_kind_check CHECK (kind IN ('simulation', 'regression'));

-- A regression run: one per regression job, with the cases it runs as they were submitted
-- (a snapshot of the catalog, so a restart or a later catalog change runs the same cases).
CREATE TABLE regressions (
    id               INTEGER PRIMARY KEY AUTOINCREMENT,
    job_id           INTEGER NOT NULL CONSTRAINT regressions_job_unique UNIQUE REFERENCES jobs (id) ON DELETE CASCADE,
    software_version TEXT    NOT NULL,
    cases_json       TEXT    NOT NULL, -- JSON [{name, text}] in run order
    cases_total      INTEGER NOT NULL CONSTRAINT regressions_cases_positive CHECK (cases_total > 0),
    created_at_ms    INTEGER NOT NULL
);

-- One row per case of a regression run, written as the case finishes.
CREATE TABLE regression_cases (
    regression_id    INTEGER NOT NULL REFERENCES regressions (id) ON DELETE CASCADE,
    idx              INTEGER NOT NULL, -- position in the run
    name             TEXT    NOT NULL,
    why              TEXT    NOT NULL,
    expected_verdict TEXT,             -- pass | loose_part; NULL when the case file is unreadable
    found_verdict    TEXT,             -- NULL when the case could not run
    pass             INTEGER NOT NULL,
    time_s           REAL    NOT NULL,
    expected_freq_hz TEXT    NOT NULL, -- JSON array
    found_freq_hz    TEXT    NOT NULL, -- JSON array
    freq_errors      TEXT    NOT NULL, -- JSON array: relative error of each expected finding
    message          TEXT    NOT NULL, -- why it failed ('' when it passed)
    PRIMARY KEY (regression_id, idx)
);
CREATE INDEX regression_cases_name ON regression_cases (name, regression_id);

-- Signatures: findings an operator confirmed as a known fault.
CREATE TABLE signatures (
    id                INTEGER PRIMARY KEY AUTOINCREMENT,
    name              TEXT    NOT NULL CONSTRAINT signatures_name_unique UNIQUE
                          CONSTRAINT signatures_name_not_empty CHECK (length(name) BETWEEN 1 AND 200),
    description       TEXT    NOT NULL DEFAULT '',
    specimen_id       INTEGER REFERENCES specimens (id),
    run_id            INTEGER REFERENCES runs (id) ON DELETE SET NULL,     -- the confirmed finding's run
    finding_id        INTEGER REFERENCES findings (id) ON DELETE SET NULL, -- and the finding
    frequency_hz      REAL    NOT NULL, -- the confirmed finding's frequency
    freq_lo_hz        REAL    NOT NULL,
    freq_hi_hz        REAL    NOT NULL,
    damping_lo        REAL    NOT NULL,
    damping_hi        REAL    NOT NULL,
    dofs              TEXT    NOT NULL, -- JSON array of pose DOFs
    region            TEXT    NOT NULL, -- centre | offset
    azimuth_deg       REAL    NOT NULL,
    offset_m          REAL,
    created_at_ms     INTEGER NOT NULL,
    updated_at_ms     INTEGER NOT NULL,
    CONSTRAINT signatures_band CHECK (freq_lo_hz > 0 AND freq_lo_hz < freq_hi_hz),
    CONSTRAINT signatures_damping CHECK (damping_lo > 0 AND damping_lo < damping_hi AND damping_hi < 1)
);

-- Matches: each finding's best signature when its run was stored (NULL: novel). Written once;
-- editing or deleting a signature later does not rewrite them (the name is kept).
CREATE TABLE finding_matches (
    finding_id     INTEGER PRIMARY KEY REFERENCES findings (id) ON DELETE CASCADE,
    run_id         INTEGER NOT NULL REFERENCES runs (id) ON DELETE CASCADE,
    signature_id   INTEGER REFERENCES signatures (id) ON DELETE SET NULL,
    signature_name TEXT,
    confidence     REAL,
    matched_at_ms  INTEGER NOT NULL
);
CREATE INDEX finding_matches_run ON finding_matches (run_id);
