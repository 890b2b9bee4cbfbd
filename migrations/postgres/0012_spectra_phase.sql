-- Spectra: the phase of the run's and the (mean) baseline's FRF in rad and the run's
-- segment-averaged coherence with its reference, per point (analysis' `ChannelPhase`). NULL
-- for points stored before this migration, and coherence NULL where it could not be averaged.
ALTER TABLE spectra ADD COLUMN run_phase_rad DOUBLE PRECISION;
ALTER TABLE spectra ADD COLUMN baseline_phase_rad DOUBLE PRECISION;
ALTER TABLE spectra ADD COLUMN coherence DOUBLE PRECISION;
-- The command the run's FRFs are referred to (analysis' `reference`, e.g. `cmd_z`); NULL for
-- runs without an analysis and runs stored before.
ALTER TABLE runs ADD COLUMN reference TEXT;
