-- Confirmation measurements of a run's findings (the narrow sweeps a job adds, issue 18):
-- each one's job, judgement and channels (in the layout of `channels`).
CREATE TABLE confirmations (
    run_id            INTEGER NOT NULL REFERENCES runs (id) ON DELETE CASCADE,
    idx               INTEGER NOT NULL,
    candidate_hz      REAL    NOT NULL, -- the finding's frequency in the first sweep
    spec_json         TEXT    NOT NULL, -- the confirmation's job spec
    twin_seed         TEXT    NOT NULL, -- u64 as decimal text: its rigid twin's seed
    sample_rate_hz    REAL    NOT NULL,
    samples           INTEGER NOT NULL, -- 0 when not measured
    measured          INTEGER NOT NULL,
    confirmed         INTEGER NOT NULL,
    confirmation_json TEXT    NOT NULL, -- the judgement, as the finding carries it
    PRIMARY KEY (run_id, idx)
);
CREATE TABLE confirmation_channels (
    run_id           INTEGER NOT NULL,
    confirmation_idx INTEGER NOT NULL,
    idx              INTEGER NOT NULL,
    kind             TEXT    NOT NULL CONSTRAINT confirmation_channels_kind_check CHECK (kind IN ('measured', 'command')),
    name             TEXT    NOT NULL,
    unit             TEXT    NOT NULL,
    data             BLOB    NOT NULL,
    PRIMARY KEY (run_id, confirmation_idx, idx),
    FOREIGN KEY (run_id, confirmation_idx) REFERENCES confirmations (run_id, idx) ON DELETE CASCADE
);
