-- Channels of a run at full rate, in the binary layout of docs/SERVICE.md ("HXC1").
CREATE TABLE channels (
    run_id BIGINT NOT NULL REFERENCES runs (id) ON DELETE CASCADE,
    idx    BIGINT NOT NULL,
    kind   TEXT    NOT NULL CONSTRAINT channels_kind_check CHECK (kind IN ('measured', 'command')),
    name   TEXT    NOT NULL,
    unit   TEXT    NOT NULL,
    data   BYTEA    NOT NULL,
    PRIMARY KEY (run_id, idx)
);
