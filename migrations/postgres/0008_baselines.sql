-- Baselines: runs marked as a specimen's known-good reference.
CREATE TABLE baselines (
    specimen_id   BIGINT NOT NULL REFERENCES specimens (id) ON DELETE CASCADE,
    run_id        BIGINT NOT NULL REFERENCES runs (id) ON DELETE CASCADE,
    created_at_ms BIGINT NOT NULL,
    PRIMARY KEY (specimen_id, run_id)
);
