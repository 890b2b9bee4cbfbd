-- Spectra: the band of several baselines (analysis' `band_lower` / `band_upper`: their mean
-- magnitude minus and plus `band_k_sigma` standard deviations, per point), where a run was
-- compared with several (a specimen's baselines). NULL against one baseline or the rigid twin,
-- and for runs stored before this migration.
ALTER TABLE spectra ADD COLUMN baseline_band_lower DOUBLE PRECISION;
ALTER TABLE spectra ADD COLUMN baseline_band_upper DOUBLE PRECISION;
