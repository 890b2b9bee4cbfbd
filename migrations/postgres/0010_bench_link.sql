-- Bench link: how a bench runs its jobs. `in_process` is the simulator inside the service
-- (the default, as before); `network` is a real-time controller reached over TCP at `addr`
-- (docs/PROTOCOL.md), one job at a time. `abort_json` holds the bench's abort limits
-- (AbortConfig; NULL = the documented defaults).
ALTER TABLE benches ADD COLUMN driver TEXT NOT NULL DEFAULT 'in_process'
    CONSTRAINT benches_driver_check CHECK (driver IN ('in_process', 'network'));
ALTER TABLE benches ADD COLUMN addr TEXT;
ALTER TABLE benches ADD COLUMN abort_json TEXT;
