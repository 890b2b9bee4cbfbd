//! The distributions a detection study draws its cases from (`hexbench study --print-spec`
//! prints the default; `--spec FILE` lays a JSON document over it: objects merge key by key,
//! anything else replaces).
//!
//! Every range is `{"min": a, "max": b}` with `a <= b` (a point when equal); masses and damping
//! ratios are drawn log-uniformly, everything else uniformly. Fractions are probabilities in
//! `[0, 1]`. Relative drifts are fractions (`0.2` = 20 %).

use serde::{Deserialize, Serialize};

/// A closed interval `[min, max]`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Range {
    /// Lower end.
    pub min: f64,
    /// Upper end (`>= min`).
    pub max: f64,
}

const fn r(min: f64, max: f64) -> Range {
    Range { min, max }
}

/// Weights of the six sweep directions (drawn in proportion; 0 leaves a DOF out).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct DofWeights {
    /// Lateral x.
    pub x: f64,
    /// Lateral y.
    pub y: f64,
    /// Vertical z.
    pub z: f64,
    /// Roll (about x).
    pub roll: f64,
    /// Pitch (about y).
    pub pitch: f64,
    /// Yaw (about z).
    pub yaw: f64,
}

impl Default for DofWeights {
    fn default() -> Self {
        Self { x: 0.0, y: 0.0, z: 1.0, roll: 0.0, pitch: 0.0, yaw: 0.0 }
    }
}

impl DofWeights {
    /// In DOF order.
    pub fn to_array(&self) -> [f64; 6] {
        [self.x, self.y, self.z, self.roll, self.pitch, self.yaw]
    }
}

/// The sweeps of one bench.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SweepDist {
    /// Which DOF is swept.
    pub dofs: DofWeights,
    /// Fraction of logarithmic sweeps (the rest linear).
    pub log_fraction: f64,
    /// Fraction with a constant-acceleration amplitude (the rest constant displacement).
    pub acceleration_fraction: f64,
    /// Start of a linear sweep, in Hz.
    pub start_hz: f64,
    /// Start of a logarithmic sweep (> 0), in Hz.
    pub log_start_hz: f64,
    /// End of every sweep, in Hz.
    pub end_hz: f64,
    /// Duration, in s.
    pub duration_s: Range,
    /// Fade-in and fade-out, in s.
    pub fade_s: f64,
    /// Displacement amplitude of a translational sweep, in m.
    pub displacement_m: Range,
    /// Displacement amplitude of a rotational sweep, in rad.
    pub displacement_rad: Range,
    /// Acceleration amplitude of a translational sweep, in m/s^2 (capped at the largest
    /// displacement of `displacement_m`).
    pub acceleration_m_s2: Range,
    /// Acceleration amplitude of a rotational sweep, in rad/s^2 (capped at the largest
    /// displacement of `displacement_rad`).
    pub acceleration_rad_s2: Range,
}

/// What one bench's draws look like.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BenchDist {
    /// Relative share of the draws on this bench (0 leaves it out).
    pub weight: f64,
    /// Mass of the specimen body, in kg.
    pub payload_mass_kg: Range,
    /// Horizontal distance of its centre of gravity from the platform centre, in m.
    pub cog_radius_m: Range,
    /// Height of its centre of gravity, in m.
    pub cog_height_m: Range,
    /// Factor on the reference inertia `[0.15, 0.15, 0.3] kg m^2 * mass / 20 kg` (the z moment
    /// then times a shape factor drawn in 0.5-1, so the moments stay a real body's).
    pub inertia_scale: Range,
    /// Mass of a loose part, in kg (log-uniform).
    pub part_mass_kg: Range,
    /// Natural frequency of a loose part (inside the swept band), in Hz.
    pub part_freq_hz: Range,
    /// Damping ratio of a loose part (log-uniform).
    pub part_damping_ratio: Range,
    /// Fraction of parts loose in all three translations (the rest: in the one translation the
    /// sweep moves most at the part's place).
    pub all_axes_fraction: f64,
    /// Fraction of parts at the platform centre (the rest: offset).
    pub centre_fraction: f64,
    /// Horizontal offset of an offset part, in m.
    pub part_offset_m: Range,
    /// Height of a part above the platform, in m.
    pub part_height_m: Range,
    /// Least motion a rotational sweep must give the part along its loose axis, as a lever arm
    /// in m: a part the sweep does not move cannot be found, and is placed again.
    pub min_lever_m: f64,
    /// Fraction of parts that work loose mid-run (the onset drawn between the fade-in and a
    /// few seconds before the sweep reaches the part's frequency: a part that works loose
    /// after that is never driven at resonance while loose).
    pub onset_fraction: f64,
    /// Fraction of parts with a clearance (rattling).
    pub gap_fraction: f64,
    /// Clearance of a rattling part, in m.
    pub gap_m: Range,
    /// The sweeps.
    pub sweep: SweepDist,
}

/// Sensor noise.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct NoiseDist {
    /// Fraction of draws at exactly 1x noise.
    pub one_x_fraction: f64,
    /// Noise factor of the others.
    pub scale: Range,
}

/// Baselines: the rigid twin, or a recording stored on a drifted bench.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BaselineDist {
    /// Fraction of draws compared with a stored baseline (the rest: the rigid twin).
    pub stored_fraction: f64,
    /// Relative drift of the muscle damping (pneumatic).
    pub muscle_damping_rel: Range,
    /// Relative drift of the supply pressure (pneumatic).
    pub supply_pressure_rel: Range,
    /// Drift of the air temperature, in K (pneumatic).
    pub air_temperature_k: Range,
    /// Relative drift of the valve conductance (pneumatic).
    pub valve_conductance_rel: Range,
    /// Relative drift of the payload mass (both benches).
    pub payload_mass_rel: Range,
    /// Muscle damping the stored baseline's bench gained, in N s/m, added after the relative
    /// drift (pneumatic): a bench with no muscle damping (the default) drifts too.
    pub muscle_damping_added_n_s_per_m: Range,
}

/// Both benches.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Benches {
    /// Seed 001's pneumatic bench.
    pub pneumatic: BenchDist,
    /// Seed 000's electric bench.
    pub electric: BenchDist,
}

/// The whole study spec.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StudySpec {
    /// Fraction of rigid specimens.
    pub rigid_fraction: f64,
    /// Fraction of the loose-part draws that carry two parts.
    pub two_parts_fraction: f64,
    /// Least relative distance between the frequencies of two parts of one draw.
    pub two_parts_min_separation_rel: f64,
    /// A finding within this relative distance of a part's frequency finds it.
    pub match_tolerance_rel: f64,
    /// The same for a rattling part (its resonance softens).
    pub rattle_match_tolerance_rel: f64,
    /// A found part's onset is right within this, in s.
    pub onset_tolerance_s: f64,
    /// An onset is observable when the part works loose at least this long before the sweep
    /// reaches its frequency, in s, ...
    pub onset_observable_lead_s: f64,
    /// ... and the sweep is at this fraction of the part's frequency or more when it works
    /// loose (below it the part moves with the platform, loose or not:
    /// [`super::PartTruth::onset_observable`]). A spec stored without it (before it existed)
    /// reads as 0, the lead alone, as it was judged then.
    #[serde(default)]
    pub onset_observable_freq_ratio: f64,
    /// Edges of the frequency bands the results are split by, in Hz (ascending).
    pub freq_bands_hz: Vec<f64>,
    /// Draws the job validation refuses (the excitation check) are drawn again, at most this
    /// many times per draw; a draw still refused then is counted as infeasible.
    pub max_redraws: u32,
    /// Sensor noise.
    pub noise: NoiseDist,
    /// Baselines.
    pub baseline: BaselineDist,
    /// The benches.
    pub benches: Benches,
    /// The pneumatic bench of every pneumatic draw, as a job's `bench` without its `model`
    /// (`null`: the default bench, `seed001-fig5`; `{"preset": "damped-servo"}` runs the same
    /// draws on the stiff, damped servo; `{"params": {"spring": {...}}}` on a changed one).
    #[serde(default)]
    pub pneumatic_bench: Option<serde_json::Value>,
    /// The `confirm` of every draw's job (`auto`, the default; `off`: the first sweep's
    /// findings stand, as before confirmation measurements; `always`). It draws nothing: the
    /// same seed gives the same draws whatever it is.
    #[serde(default)]
    pub confirm: hexbench_sim::Confirm,
}

impl Default for StudySpec {
    fn default() -> Self {
        let pneumatic = BenchDist {
            weight: 0.9,
            payload_mass_kg: r(8.0, 40.0),
            cog_radius_m: r(0.0, 0.03),
            cog_height_m: r(0.01, 0.08),
            inertia_scale: r(0.5, 2.0),
            part_mass_kg: r(0.02, 2.0),
            part_freq_hz: r(3.0, 17.0),
            part_damping_ratio: r(0.005, 0.1),
            all_axes_fraction: 0.3,
            centre_fraction: 0.4,
            part_offset_m: r(0.06, 0.15),
            part_height_m: r(0.02, 0.12),
            min_lever_m: 0.06,
            onset_fraction: 0.15,
            gap_fraction: 0.1,
            gap_m: r(0.0005, 0.002),
            sweep: SweepDist {
                dofs: DofWeights { x: 0.14, y: 0.14, z: 0.3, roll: 0.14, pitch: 0.14, yaw: 0.14 },
                log_fraction: 0.25,
                acceleration_fraction: 0.25,
                start_hz: 0.0,
                log_start_hz: 2.0,
                end_hz: 18.0,
                duration_s: r(90.0, 90.0),
                fade_s: 2.0,
                displacement_m: r(0.0007, 0.001),
                displacement_rad: r(0.002, 0.003),
                acceleration_m_s2: r(1.5, 4.0),
                acceleration_rad_s2: r(4.0, 10.0),
            },
        };
        let electric = BenchDist {
            weight: 0.1,
            part_mass_kg: r(300.0, 6000.0),
            part_freq_hz: r(9.0, 13.0),
            gap_fraction: 0.0,
            sweep: SweepDist {
                dofs: DofWeights::default(),
                log_fraction: 0.25,
                acceleration_fraction: 0.0,
                start_hz: 8.0,
                log_start_hz: 8.0,
                end_hz: 14.0,
                duration_s: r(60.0, 60.0),
                fade_s: 2.0,
                displacement_m: r(3.0e-6, 3.5e-6),
                displacement_rad: r(1.0e-5, 1.0e-5),
                acceleration_m_s2: r(0.02, 0.02),
                acceleration_rad_s2: r(0.05, 0.05),
            },
            ..pneumatic
        };
        Self {
            rigid_fraction: 0.5,
            two_parts_fraction: 0.2,
            two_parts_min_separation_rel: 0.15,
            match_tolerance_rel: 0.1,
            rattle_match_tolerance_rel: 0.15,
            onset_tolerance_s: 5.0,
            onset_observable_lead_s: 5.0,
            onset_observable_freq_ratio: 0.6,
            freq_bands_hz: vec![3.0, 7.0, 12.0, 17.0],
            max_redraws: 20,
            noise: NoiseDist { one_x_fraction: 0.5, scale: r(1.0, 5.0) },
            baseline: BaselineDist {
                stored_fraction: 0.5,
                muscle_damping_rel: r(-0.2, 0.2),
                muscle_damping_added_n_s_per_m: r(0.0, 20.0),
                supply_pressure_rel: r(-0.05, 0.05),
                air_temperature_k: r(-10.0, 10.0),
                valve_conductance_rel: r(-0.1, 0.1),
                payload_mass_rel: r(-0.02, 0.02),
            },
            benches: Benches { pneumatic, electric },
            pneumatic_bench: None,
            confirm: hexbench_sim::Confirm::Auto,
        }
    }
}

impl StudySpec {
    /// The default spec with `text` (a JSON document, possibly partial) laid over it, then
    /// checked.
    ///
    /// # Errors
    /// The JSON path of the first bad field and why (unknown field, wrong type, empty range,
    /// a fraction outside `[0, 1]`, a negative count).
    pub fn from_overrides(text: &str) -> Result<Self, String> {
        let over: serde_json::Value = serde_json::from_str(text).map_err(|e| format!("spec: {e}"))?;
        if !over.is_object() {
            return Err("spec: must be a JSON object".into());
        }
        let mut base = serde_json::to_value(Self::default()).map_err(|e| format!("spec: {e}"))?;
        hexbench_sim::overlay(&mut base, over);
        let spec: Self = serde_path_to_error::deserialize(base).map_err(|e| format!("spec.{}: {}", e.path(), e.inner()))?;
        spec.validate().map_err(|(field, why)| format!("spec.{field}: {why}"))?;
        Ok(spec)
    }

    /// The bench spec of the pneumatic draws (`{"model": "pneumatic"}` with
    /// `pneumatic_bench` laid over it); [`StudySpec::validate`] also builds the bench.
    pub fn pneumatic_bench_spec(&self) -> Result<hexbench_sim::BenchSpec, (String, String)> {
        let mut v = serde_json::json!({"model": "pneumatic"});
        if let Some(over) = &self.pneumatic_bench {
            if !over.is_object() || over.get("model").is_some() {
                return Err(("pneumatic_bench".into(), "must be an object without `model` (it is the pneumatic bench's)".into()));
            }
            hexbench_sim::overlay(&mut v, over.clone());
        }
        serde_path_to_error::deserialize(v).map_err(|e| (format!("pneumatic_bench.{}", e.path()), e.inner().to_string()))
    }

    /// The first value out of its range, as `(field path, reason)`.
    pub fn validate(&self) -> Result<(), (String, String)> {
        self.pneumatic_bench_spec()?.build().map_err(|e| ("pneumatic_bench".to_string(), e.to_string()))?;
        let fraction = |field: &str, v: f64| {
            if v.is_finite() && (0.0..=1.0).contains(&v) {
                Ok(())
            } else {
                Err((field.to_string(), format!("must be a fraction in [0, 1], got {v}")))
            }
        };
        let nonneg = |field: &str, v: f64| {
            if v.is_finite() && v >= 0.0 { Ok(()) } else { Err((field.to_string(), format!("must be a finite number >= 0, got {v}"))) }
        };
        let range = |field: &str, v: Range, positive: bool| {
            if !(v.min.is_finite() && v.max.is_finite()) {
                return Err((field.to_string(), "min and max must be finite".to_string()));
            }
            if v.min > v.max {
                return Err((field.to_string(), format!("empty range: min {} > max {}", v.min, v.max)));
            }
            if positive && v.min <= 0.0 {
                return Err((format!("{field}.min"), format!("must be positive, got {}", v.min)));
            }
            if !positive && v.min < 0.0 {
                return Err((format!("{field}.min"), format!("must be >= 0, got {}", v.min)));
            }
            Ok(())
        };
        let drift = |field: &str, v: Range| {
            if v.min.is_finite() && v.max.is_finite() && v.min <= v.max {
                Ok(())
            } else {
                Err((field.to_string(), format!("empty or non-finite range: min {} max {}", v.min, v.max)))
            }
        };
        fraction("rigid_fraction", self.rigid_fraction)?;
        fraction("two_parts_fraction", self.two_parts_fraction)?;
        nonneg("two_parts_min_separation_rel", self.two_parts_min_separation_rel)?;
        fraction("match_tolerance_rel", self.match_tolerance_rel)?;
        fraction("rattle_match_tolerance_rel", self.rattle_match_tolerance_rel)?;
        nonneg("onset_tolerance_s", self.onset_tolerance_s)?;
        nonneg("onset_observable_lead_s", self.onset_observable_lead_s)?;
        fraction("onset_observable_freq_ratio", self.onset_observable_freq_ratio)?;
        if self.freq_bands_hz.len() < 2 {
            return Err(("freq_bands_hz".into(), "needs at least two edges".into()));
        }
        if !self.freq_bands_hz.windows(2).all(|w| w[0].is_finite() && w[1].is_finite() && w[0] < w[1]) {
            return Err(("freq_bands_hz".into(), "edges must be finite and strictly ascending".into()));
        }
        fraction("noise.one_x_fraction", self.noise.one_x_fraction)?;
        range("noise.scale", self.noise.scale, true)?;
        let b = &self.baseline;
        fraction("baseline.stored_fraction", b.stored_fraction)?;
        drift("baseline.muscle_damping_rel", b.muscle_damping_rel)?;
        drift("baseline.supply_pressure_rel", b.supply_pressure_rel)?;
        drift("baseline.air_temperature_k", b.air_temperature_k)?;
        drift("baseline.valve_conductance_rel", b.valve_conductance_rel)?;
        drift("baseline.payload_mass_rel", b.payload_mass_rel)?;
        range("baseline.muscle_damping_added_n_s_per_m", b.muscle_damping_added_n_s_per_m, false)?;
        for (rel, lo) in [
            ("muscle_damping_rel", b.muscle_damping_rel.min),
            ("supply_pressure_rel", b.supply_pressure_rel.min),
            ("valve_conductance_rel", b.valve_conductance_rel.min),
            ("payload_mass_rel", b.payload_mass_rel.min),
        ] {
            if lo <= -1.0 {
                return Err((format!("baseline.{rel}.min"), format!("must be above -1, got {lo}")));
            }
        }
        for (name, d) in [("pneumatic", &self.benches.pneumatic), ("electric", &self.benches.electric)] {
            let f = |x: &str| format!("benches.{name}.{x}");
            nonneg(&f("weight"), d.weight)?;
            range(&f("payload_mass_kg"), d.payload_mass_kg, true)?;
            range(&f("cog_radius_m"), d.cog_radius_m, false)?;
            drift(&f("cog_height_m"), d.cog_height_m)?;
            range(&f("inertia_scale"), d.inertia_scale, true)?;
            range(&f("part_mass_kg"), d.part_mass_kg, true)?;
            range(&f("part_freq_hz"), d.part_freq_hz, true)?;
            range(&f("part_damping_ratio"), d.part_damping_ratio, true)?;
            fraction(&f("all_axes_fraction"), d.all_axes_fraction)?;
            fraction(&f("centre_fraction"), d.centre_fraction)?;
            range(&f("part_offset_m"), d.part_offset_m, false)?;
            drift(&f("part_height_m"), d.part_height_m)?;
            nonneg(&f("min_lever_m"), d.min_lever_m)?;
            fraction(&f("onset_fraction"), d.onset_fraction)?;
            fraction(&f("gap_fraction"), d.gap_fraction)?;
            range(&f("gap_m"), d.gap_m, true)?;
            let s = &d.sweep;
            let g = |x: &str| format!("benches.{name}.sweep.{x}");
            let w = s.dofs.to_array();
            for (k, v) in hexbench_core::layout::DOF_NAMES.iter().zip(w) {
                nonneg(&g(&format!("dofs.{k}")), v)?;
            }
            if d.weight > 0.0 && w.iter().sum::<f64>() <= 0.0 {
                return Err((g("dofs"), "at least one weight must be positive".into()));
            }
            fraction(&g("log_fraction"), s.log_fraction)?;
            fraction(&g("acceleration_fraction"), s.acceleration_fraction)?;
            nonneg(&g("start_hz"), s.start_hz)?;
            if !(s.log_start_hz.is_finite() && s.log_start_hz > 0.0) {
                return Err((g("log_start_hz"), format!("must be positive, got {}", s.log_start_hz)));
            }
            if !(s.end_hz.is_finite() && s.end_hz > s.start_hz.max(s.log_start_hz)) {
                return Err((g("end_hz"), format!("must be above start_hz and log_start_hz, got {}", s.end_hz)));
            }
            if d.part_freq_hz.min <= s.start_hz.max(s.log_start_hz) || d.part_freq_hz.max >= s.end_hz {
                return Err((
                    f("part_freq_hz"),
                    format!("must lie inside the swept band ({} .. {} Hz)", s.start_hz.max(s.log_start_hz), s.end_hz),
                ));
            }
            range(&g("duration_s"), s.duration_s, true)?;
            nonneg(&g("fade_s"), s.fade_s)?;
            range(&g("displacement_m"), s.displacement_m, true)?;
            range(&g("displacement_rad"), s.displacement_rad, true)?;
            range(&g("acceleration_m_s2"), s.acceleration_m_s2, true)?;
            range(&g("acceleration_rad_s2"), s.acceleration_rad_s2, true)?;
        }
        if self.benches.pneumatic.weight + self.benches.electric.weight <= 0.0 {
            return Err(("benches".into(), "at least one bench weight must be positive".into()));
        }
        Ok(())
    }

    /// The band index of a frequency (`None` outside every band).
    pub fn band_of(&self, freq_hz: f64) -> Option<usize> {
        self.freq_bands_hz
            .windows(2)
            .position(|w| freq_hz >= w[0] && freq_hz < w[1])
            .or_else(|| (self.freq_bands_hz.last() == Some(&freq_hz)).then(|| self.freq_bands_hz.len() - 2))
    }

    /// A band's label, e.g. `7-12 Hz`.
    pub fn band_label(&self, band: Option<usize>) -> String {
        match band {
            Some(i) => format!("{}-{} Hz", self.freq_bands_hz[i], self.freq_bands_hz[i + 1]),
            None => "outside bands".into(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_default_is_valid_and_round_trips() {
        let d = StudySpec::default();
        d.validate().unwrap();
        let text = serde_json::to_string(&d).unwrap();
        assert_eq!(StudySpec::from_overrides(&text).unwrap(), d);
        assert_eq!(StudySpec::from_overrides("{}").unwrap(), d);
    }

    #[test]
    fn an_override_merges() {
        let s = StudySpec::from_overrides(r#"{"rigid_fraction": 0.3, "benches": {"electric": {"weight": 0}}}"#).unwrap();
        assert_eq!(s.rigid_fraction, 0.3);
        assert_eq!(s.benches.electric.weight, 0.0);
        assert_eq!(s.benches.electric.part_mass_kg, StudySpec::default().benches.electric.part_mass_kg);
    }

    #[test]
    fn bad_fields_are_named() {
        let e = StudySpec::from_overrides(r#"{"benches": {"pneumatic": {"part_mass": {"min": 1, "max": 2}}}}"#).unwrap_err();
        assert!(e.starts_with("spec.benches.pneumatic") && e.contains("part_mass"), "{e}");
        let e = StudySpec::from_overrides(r#"{"benches": {"pneumatic": {"part_mass_kg": {"min": 2, "max": 1}}}}"#).unwrap_err();
        assert!(e.starts_with("spec.benches.pneumatic.part_mass_kg: empty range"), "{e}");
        let e = StudySpec::from_overrides(r#"{"max_redraws": -1}"#).unwrap_err();
        assert!(e.starts_with("spec.max_redraws"), "{e}");
        let e = StudySpec::from_overrides(r#"{"rigid_fraction": 1.5}"#).unwrap_err();
        assert!(e.starts_with("spec.rigid_fraction: must be a fraction"), "{e}");
        let e = StudySpec::from_overrides(r#"{"onset_observable_freq_ratio": 1.2}"#).unwrap_err();
        assert!(e.starts_with("spec.onset_observable_freq_ratio: must be a fraction"), "{e}");
        // A stored spec from before the field reads as 0 (the lead alone), as it was judged.
        let mut stored = serde_json::to_value(StudySpec::default()).unwrap();
        stored.as_object_mut().unwrap().remove("onset_observable_freq_ratio");
        let old: StudySpec = serde_json::from_value(stored).unwrap();
        assert_eq!(old.onset_observable_freq_ratio, 0.0);
        let e = StudySpec::from_overrides(r#"{"benches": {"electric": {"part_freq_hz": {"min": 5, "max": 13}}}}"#).unwrap_err();
        assert!(e.starts_with("spec.benches.electric.part_freq_hz: must lie inside"), "{e}");
        let e = StudySpec::from_overrides(r#"{"pneumatic_bench": {"preset": "stiff"}}"#).unwrap_err();
        assert!(e.starts_with("spec.pneumatic_bench") && e.contains("stiff"), "{e}");
        let e = StudySpec::from_overrides(r#"{"pneumatic_bench": {"params": {"substeps": 0}}}"#).unwrap_err();
        assert!(e.starts_with("spec.pneumatic_bench") && e.contains("substeps"), "{e}");
        let e = StudySpec::from_overrides(r#"{"pneumatic_bench": {"model": "electric"}}"#).unwrap_err();
        assert!(e.starts_with("spec.pneumatic_bench: must be an object without `model`"), "{e}");
    }

    #[test]
    fn the_pneumatic_bench_can_be_a_preset_or_changed_parameters() {
        use hexbench_sim::BenchSpec;
        use hexbench_sim::pneumatic::{PneumaticParams, PneumaticPreset};
        let params = |s: &StudySpec| match s.pneumatic_bench_spec().unwrap() {
            BenchSpec::Pneumatic { params, .. } => params,
            BenchSpec::Electric { .. } => unreachable!(),
        };
        assert_eq!(params(&StudySpec::default()), PneumaticParams::default());
        let servo = StudySpec::from_overrides(r#"{"pneumatic_bench": {"preset": "damped-servo"}}"#).unwrap();
        assert_eq!(params(&servo), PneumaticPreset::DampedServo.params());
        let soft = StudySpec::from_overrides(
            r#"{"pneumatic_bench": {"params": {"spring": {"stiffness": [5000, 5000, 10000, 1000, 1000, 100]}}}}"#,
        )
        .unwrap();
        assert_eq!(params(&soft).spring.stiffness[3], 1000.0);
    }

    #[test]
    fn bands() {
        let s = StudySpec::default();
        assert_eq!(s.band_of(3.0), Some(0));
        assert_eq!(s.band_of(11.0), Some(1));
        assert_eq!(s.band_of(17.0), Some(2));
        assert_eq!(s.band_of(2.0), None);
        assert_eq!(s.band_label(Some(1)), "7-12 Hz");
    }
}
