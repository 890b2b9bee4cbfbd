-- Spectra: per run and channel, the FRF magnitudes on the analysis grid.
CREATE TABLE spectra (
    run_id             BIGINT NOT NULL REFERENCES runs (id) ON DELETE CASCADE,
    channel            TEXT    NOT NULL,
    idx                BIGINT NOT NULL,
    freq_hz            DOUBLE PRECISION    NOT NULL,
    run_magnitude      DOUBLE PRECISION    NOT NULL,
    baseline_magnitude DOUBLE PRECISION    NOT NULL,
    ratio_magnitude    DOUBLE PRECISION    NOT NULL,
    PRIMARY KEY (run_id, channel, idx)
);
