mod common;

use common::*;
use hexbench_analysis::*;

fn run_detect(run: &Recording, base: &Recording, with_model: bool) -> Verdict {
    let model = TestBench;
    let m: Option<&dyn BenchModel> = if with_model { Some(&model) } else { None };
    detect(run, std::slice::from_ref(base), m, &DetectConfig::default()).unwrap()
}

fn baseline(seed: u64) -> Recording {
    simulate(&[rigid_part()], &Sweep::default(), &Noise::default(), seed)
}

#[test]
fn loose_part_11hz_fit_is_accurate() {
    let base = baseline(1);
    let run = simulate(&[Part::loose(0.5, 11.0, 0.02)], &Sweep::default(), &Noise::default(), 2);
    let v = run_detect(&run, &base, true);
    eprintln!("{}", serde_json::to_string_pretty(&v).unwrap());
    assert_eq!(v.verdict, VerdictKind::LoosePart);
    let f = &v.findings[0];
    assert!((f.frequency_hz - 11.0).abs() < 0.005 * 11.0, "{f:?}");
    assert!((f.damping_ratio - 0.02).abs() < 0.1 * 0.02, "{f:?}");
    assert_eq!(f.kind, FindingKind::New);
    assert!(f.dofs.contains(&"z".to_string()));
    assert_eq!(f.location.region, Region::Centre, "{f:?}");
    let m = f.mass_kg.unwrap();
    assert!((m - 0.5).abs() < 0.03, "{m}");
    let se = f.mass_std_err_kg.unwrap();
    assert!(se > 0.0 && se < 0.02, "{se}");
    // A linear part: not flagged non-linear, no warning; the half-power cross-check agrees
    // with the fit (0.0202 measured), and the peak stands 2.1 dB over the baseline's.
    assert!(!f.nonlinear && f.warnings.is_empty(), "{f:?}");
    let hp = f.half_power_damping_ratio.unwrap();
    assert!((hp - 0.02).abs() < 0.1 * 0.02, "{hp}");
    assert!(f.strength_db > 1.0 && f.strength_db < 6.0, "{}", f.strength_db);
}

#[test]
fn noise_only_passes() {
    let base = baseline(11);
    let run = baseline(12);
    for model in [true, false] {
        let v = run_detect(&run, &base, model);
        assert_eq!(v.verdict, VerdictKind::Pass, "{v:?}");
    }
}

fn loose(parts: &[Part], seed: u64) -> Recording {
    simulate(parts, &Sweep::default(), &Noise::default(), seed)
}

#[test]
fn loose_part_6hz_found() {
    let v = run_detect(&loose(&[Part::loose(0.5, 6.0, 0.02)], 3), &baseline(4), true);
    let f = &v.findings[0];
    assert!((f.frequency_hz - 6.0).abs() < 0.02 * 6.0, "{v:?}");
    assert!((f.damping_ratio - 0.02).abs() < 0.2 * 0.02, "{v:?}");
}

#[test]
fn pose_only_finds_11hz() {
    let v = run_detect(&loose(&[Part::loose(0.5, 11.0, 0.02)], 5), &baseline(6), false);
    assert_eq!(v.verdict, VerdictKind::LoosePart, "{v:?}");
    let f = v.findings.iter().find(|f| (f.frequency_hz - 11.0).abs() < 0.22).expect("11 Hz finding");
    assert!((f.damping_ratio - 0.02).abs() < 0.2 * 0.02, "{f:?}");
    assert_eq!(f.kind, FindingKind::New);
}

#[test]
fn offset_part_gives_azimuth() {
    let mut p = Part::loose(0.5, 11.0, 0.02);
    p.x_m = 0.12;
    let mut b = rigid_part();
    b.x_m = 0.12;
    let base = simulate(&[b], &Sweep::default(), &Noise::default(), 7);
    let v = run_detect(&loose(&[p], 8), &base, true);
    let f = &v.findings[0];
    assert_eq!(f.location.region, Region::Offset, "{f:?}");
    assert!(f.location.azimuth_deg.abs() < 10.0, "{f:?}");
    let off = f.location.offset_m.unwrap();
    assert!((off - 0.12).abs() < 0.03, "{off}");
    // +y offset: azimuth 90 deg (pose-only gives the direction too).
    let mut p = Part::loose(0.5, 11.0, 0.02);
    p.y_m = 0.12;
    let mut b = rigid_part();
    b.y_m = 0.12;
    let base = simulate(&[b], &Sweep::default(), &Noise::default(), 9);
    let run = loose(&[p], 10);
    let v = run_detect(&run, &base, true);
    assert!((v.findings[0].location.azimuth_deg - 90.0).abs() < 10.0, "{v:?}");
    let v = run_detect(&run, &base, false);
    let f = v.findings.iter().find(|f| (f.frequency_hz - 11.0).abs() < 0.3).unwrap();
    assert!((f.location.azimuth_deg - 90.0).abs() < 15.0, "{f:?}");
}

#[test]
fn two_parts_both_found() {
    let parts = [Part::loose(0.5, 7.0, 0.02), Part::loose(0.5, 13.0, 0.02)];
    let rigid = [parts[0].rigid(), parts[1].rigid()];
    let base = simulate(&rigid, &Sweep::default(), &Noise::default(), 13);
    let v = run_detect(&loose(&parts, 14), &base, true);
    for fexp in [7.0, 13.0] {
        assert!(v.findings.iter().any(|f| (f.frequency_hz - fexp).abs() < 0.02 * fexp), "{fexp}: {v:?}");
    }
}

#[test]
fn vanished_resonance_is_labelled() {
    let base = loose(&[Part::loose(0.5, 11.0, 0.02)], 15);
    let run = baseline(16);
    let v = run_detect(&run, &base, true);
    let f = &v.findings[0];
    assert_eq!(f.kind, FindingKind::Vanished, "{v:?}");
    assert!((f.frequency_hz - 11.0).abs() < 0.02 * 11.0);
}

#[test]
fn onset_mid_test_is_located() {
    // The part comes loose at 45 s, after the sweep passed 11 Hz: the frequency response sees
    // the mass decoupling above f(45 s) and the drop onto its spring; the change point of the
    // driven-wrench residual (`analysis/src/onset.rs`) gives the onset. This test was ignored
    // as a known limitation until that detector came (the catalog's onset-45s passes too).
    let mut p = Part::loose(0.5, 11.0, 0.02);
    p.loose_at_s = Some(45.0);
    let v = run_detect(&loose(&[p], 17), &baseline(18), true);
    assert_eq!(v.verdict, VerdictKind::LoosePart);
    let t = v.findings.iter().find_map(|f| f.onset_s).unwrap_or_else(|| panic!("{v:?}"));
    assert!((t - 45.0).abs() < 5.0, "{t}");
}

#[test]
fn a_part_loose_from_the_start_has_no_onset() {
    let v = run_detect(&loose(&[Part::loose(0.5, 11.0, 0.02)], 19), &baseline(20), true);
    assert_eq!(v.findings[0].onset_s, None, "{v:?}");
}

#[test]
fn incompatible_comparisons_are_refused() {
    let base = baseline(21);
    let mut run = baseline(22);
    run.sample_rate_hz = 500.0;
    let cfg = DetectConfig::default();
    assert!(matches!(detect(&run, std::slice::from_ref(&base), None, &cfg), Err(AnalysisError::SampleRateMismatch { .. })));
    let sweep = Sweep { amplitude_m: 1.1e-3, ..Sweep::default() };
    let run = simulate(&[rigid_part()], &sweep, &Noise::default(), 23);
    match detect(&run, std::slice::from_ref(&base), None, &cfg) {
        Err(AnalysisError::ExcitationMismatch { channel, rms_difference }) => {
            assert_eq!(channel, "cmd_z");
            assert!(rms_difference > 0.05);
        }
        other => panic!("{other:?}"),
    }
    let mut run = baseline(24);
    run.channels.pop();
    assert!(matches!(detect(&run, std::slice::from_ref(&base), None, &cfg), Err(AnalysisError::ChannelSetMismatch { .. })));
    assert!(matches!(detect(&base, &[], None, &cfg), Err(AnalysisError::NoBaseline)));
}

#[test]
fn csv_round_trip_gives_same_verdict() {
    let base = baseline(25);
    let run = loose(&[Part::loose(0.5, 11.0, 0.02)], 26);
    let run2 = read_csv(&write_csv(&run).unwrap()).unwrap();
    let base2 = read_csv(&write_csv(&base).unwrap()).unwrap();
    assert_eq!(run2, run);
    assert_eq!(run_detect(&run2, &base2, true), run_detect(&run, &base, true));
}

#[test]
fn several_baselines_band_and_pass() {
    let bases = [baseline(31), baseline(32), baseline(33)];
    let mut d = Detector::new(DetectConfig::default());
    let a = d.analyze(&baseline(34), &bases, Some(&TestBench)).unwrap();
    assert_eq!(a.verdict.verdict, VerdictKind::Pass, "{:?}", a.verdict);
    assert!(a.channels.iter().all(|c| c.band_upper.is_some()));
    let a = d.analyze(&loose(&[Part::loose(0.5, 11.0, 0.02)], 35), &bases, Some(&TestBench)).unwrap();
    assert!((a.verdict.findings[0].frequency_hz - 11.0).abs() < 0.22);
    // The baselines' spread bounds the wrench noise in its own unit (N per driven unit,
    // divided by w^4 into kg^2): the mass stays as sure as with one baseline.
    let f = &a.verdict.findings[0];
    let (m, se) = (f.mass_kg.unwrap(), f.mass_std_err_kg.unwrap());
    assert!((m - 0.5).abs() < 0.05 && se > 0.0 && se < 0.02, "{m} +- {se}");
    let json = serde_json::to_string(&a).unwrap();
    assert!(json.contains("\"verdict\":\"loose_part\""));
    assert!(json.contains("\"region\":\"centre\""));
}

/// Issues 3 and 8: a baseline in which the bench lost control at 60 s (every measured
/// channel then oscillates at 4 Hz with 30 times its own RMS, as the pneumatic bench does when
/// its valves cannot deliver a lateral sweep) is analysed up to 58 s only: the 11 Hz part is
/// found, nothing else, and the verdict says where the record was cut. Without the guard the
/// collapse swamps the comparison.
#[test]
fn a_baseline_that_lost_control_is_cut_before_the_loss() {
    let run = loose(&[Part::loose(0.5, 11.0, 0.02)], 21);
    let mut base = baseline(22);
    let fs = base.sample_rate_hz;
    for c in &mut base.channels {
        let mean = c.samples.iter().sum::<f64>() / c.samples.len() as f64;
        let rms = (c.samples.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / c.samples.len() as f64).sqrt();
        for (i, v) in c.samples.iter_mut().enumerate().skip((60.0 * fs) as usize) {
            *v += 30.0 * rms * (std::f64::consts::TAU * 4.0 * i as f64 / fs).sin();
        }
    }
    let model = TestBench;
    let verdict = |cfg: &DetectConfig| detect(&run, std::slice::from_ref(&base), Some(&model), cfg).unwrap();
    let v = verdict(&DetectConfig::default());
    assert_eq!(v.verdict, VerdictKind::LoosePart, "{v:?}");
    assert_eq!(v.findings.len(), 1, "{v:?}");
    // The same one part: 11 Hz, about 0.5 kg, loose from the start.
    let one_part = |v: &Verdict| {
        v.findings.len() == 1
            && (v.findings[0].frequency_hz - 11.0).abs() < 0.01 * 11.0
            && v.findings[0].mass_kg.is_some_and(|m| (m - 0.5).abs() < 0.15)
            && v.findings[0].onset_s.is_none()
    };
    assert!(one_part(&v), "{v:?}");
    let w = v.warnings.iter().find(|w| w.contains("lost control")).expect("control-loss warning");
    assert!(w.contains("t = 60.00 s in the baseline 1") && w.contains("analysed up to t = 58.00 s"), "{w}");
    // The guard disabled: the collapse corrupts the comparison (a mass several times the
    // part's and a spurious onset at the collapse, or false findings).
    let off = DetectConfig { control_loss: ControlLossConfig { ratio: 0.0, ..ControlLossConfig::default() }, ..DetectConfig::default() };
    let v = verdict(&off);
    assert!(!one_part(&v) && !v.warnings.iter().any(|w| w.contains("lost control")), "{v:?}");
}

/// A baseline prepared once gives, for every run against it, the analysis of the recording
/// itself, field for field: with and without the bench model, for several runs, for several
/// baselines, and when its preparation does not fit (prepared without the model, analysed
/// with it; a baseline that lost control, cut and prepared again).
#[test]
fn a_prepared_baseline_gives_the_same_analysis() {
    let base = baseline(41);
    let model = TestBench;
    let mut d = Detector::new(DetectConfig::default());
    let runs = [loose(&[Part::loose(0.5, 11.0, 0.02)], 42), baseline(43)];
    for m in [Some(&model as &dyn BenchModel), None] {
        let prepared = [d.prepare_baseline(base.clone(), m).unwrap()];
        assert_eq!(prepared[0].recording(), &base);
        for run in &runs {
            let direct = d.analyze(run, std::slice::from_ref(&base), m).unwrap();
            assert_eq!(d.analyze_prepared(run, &prepared, m).unwrap(), direct);
        }
    }
    // Prepared without the model, analysed with it: prepared again, same result.
    let pose_only = [d.prepare_baseline(base.clone(), None).unwrap()];
    let direct = d.analyze(&runs[0], std::slice::from_ref(&base), Some(&model)).unwrap();
    assert_eq!(d.analyze_prepared(&runs[0], &pose_only, Some(&model)).unwrap(), direct);
    // Several baselines.
    let bases = [baseline(44), baseline(45)];
    let prepared: Vec<PreparedBaseline> = bases.iter().map(|b| d.prepare_baseline(b.clone(), Some(&model)).unwrap()).collect();
    let direct = d.analyze(&runs[0], &bases, Some(&model)).unwrap();
    assert_eq!(d.analyze_prepared(&runs[0], &prepared, Some(&model)).unwrap(), direct);
    assert_eq!(direct.verdict.verdict, VerdictKind::LoosePart);
    // A baseline that lost control at 60 s: cut and prepared again for each run.
    let mut lost = baseline(46);
    let fs = lost.sample_rate_hz;
    for c in &mut lost.channels {
        for (i, v) in c.samples.iter_mut().enumerate().skip((60.0 * fs) as usize) {
            *v += 0.05 * (std::f64::consts::TAU * 4.0 * i as f64 / fs).sin();
        }
    }
    let prepared = [d.prepare_baseline(lost.clone(), Some(&model)).unwrap()];
    let direct = d.analyze(&runs[0], std::slice::from_ref(&lost), Some(&model)).unwrap();
    assert!(direct.verdict.warnings.iter().any(|w| w.contains("lost control")), "{:?}", direct.verdict);
    assert_eq!(d.analyze_prepared(&runs[0], &prepared, Some(&model)).unwrap(), direct);
    // A different excitation is refused as for a recording.
    let other = simulate(&[rigid_part()], &Sweep { amplitude_m: 1.1e-3, ..Sweep::default() }, &Noise::default(), 47);
    let prepared = [d.prepare_baseline(base.clone(), Some(&model)).unwrap()];
    assert!(matches!(d.analyze_prepared(&other, &prepared, Some(&model)), Err(AnalysisError::ExcitationMismatch { .. })));
    assert!(matches!(d.analyze_prepared(&other, &[], Some(&model)), Err(AnalysisError::NoBaseline)));
    // A bad baseline is refused when it is prepared.
    let mut bad = base.clone();
    bad.channels[0].samples[10] = f64::NAN;
    assert!(matches!(d.prepare_baseline(bad, Some(&model)), Err(AnalysisError::NonFinite { .. })));
}

/// The report lists the candidates that were not reported, each with the rule that rejected
/// it: here a broad servo-mode mismatch absent from the driven DOF, and a real part whose
/// apparent mass is below a raised `min_part_mass_kg`.
#[test]
fn the_report_lists_rejected_candidates_with_their_reason() {
    let base = baseline(51);
    let run = loose(&[Part::loose(0.5, 11.0, 0.02)], 52);
    let model = TestBench;
    let cfg = DetectConfig::default();
    let mut d = Detector::new(cfg);
    let a = d.analyze(&run, std::slice::from_ref(&base), Some(&model)).unwrap();
    assert_eq!(a.verdict.verdict, VerdictKind::LoosePart);
    assert_eq!(a.verdict.findings.len(), 1, "{:?}", a.verdict);
    // The scan judged at most `max_findings` candidates (it also stops when no fit is left,
    // or on one below the threshold: then that one is its last).
    let from_scan =
        |r: &&RejectedCandidate| !matches!(r.reason, Rejection::Degenerate | Rejection::BroadTrend { .. } | Rejection::BelowMinMass { .. });
    let scan_rejected: Vec<&RejectedCandidate> = a.rejected.iter().filter(from_scan).collect();
    assert!(scan_rejected.len() < cfg.max_findings, "{:?}", a.rejected);
    if let Some(k) = scan_rejected.iter().position(|r| matches!(r.reason, Rejection::BelowMinSnr { .. })) {
        assert_eq!(k, scan_rejected.len() - 1, "{:?}", a.rejected);
    }
    for r in &a.rejected {
        assert_eq!(r.snr < cfg.min_snr, matches!(r.reason, Rejection::BelowMinSnr { .. }), "{r:?}");
        assert!(a.verdict.findings.iter().all(|f| f.frequency_hz != r.frequency_hz), "{r:?}");
    }
    // A strong broad fit that the driven wrench does not carry (0.35 sigma there): not a part.
    let servo = a
        .rejected
        .iter()
        .find(|r| matches!(r.reason, Rejection::NotInDrivenDof { significance, .. } if significance < cfg.coefficient_sigma))
        .unwrap_or_else(|| panic!("no driven-DOF rejection in {:?}", a.rejected));
    assert!(servo.snr > cfg.min_snr && (servo.frequency_hz - 11.0).abs() > 1.0, "{servo:?}");

    // The same part against a mass threshold of 2 kg: rejected as below it, with its mass.
    let mut heavy = Detector::new(DetectConfig { min_part_mass_kg: 2.0, ..DetectConfig::default() });
    let a = heavy.analyze(&run, std::slice::from_ref(&base), Some(&model)).unwrap();
    assert_eq!(a.verdict.verdict, VerdictKind::Pass, "{:?}", a.verdict);
    let part = a
        .rejected
        .iter()
        .find(|r| matches!(r.reason, Rejection::BelowMinMass { .. }))
        .unwrap_or_else(|| panic!("no mass rejection in {:?}", a.rejected));
    assert!((part.frequency_hz - 11.0).abs() < 0.05 * 11.0, "{part:?}");
    let Rejection::BelowMinMass { mass_kg, min_part_mass_kg } = part.reason else { unreachable!() };
    assert_eq!(min_part_mass_kg, 2.0);
    assert!(mass_kg > 0.3 && mass_kg < 0.7, "{mass_kg}");
    // As the report serialises it: the rule by name, with its numbers.
    let json = serde_json::to_value(&a).unwrap();
    let listed = json["rejected"].as_array().unwrap();
    assert!(
        listed
            .iter()
            .any(|r| r["reason"]["rule"] == "below_min_mass" && r["frequency_hz"].as_f64().is_some() && r["snr"].as_f64().is_some()),
        "{listed:?}"
    );
    // A report stored before the field existed still decodes.
    let mut old = json.clone();
    old.as_object_mut().unwrap().remove("rejected");
    let back: Analysis = serde_json::from_value(old).unwrap();
    assert!(back.rejected.is_empty());
}

/// The dashboard's coherence: the driven pose against the reference over the swept band, and
/// one curve per channel on the analysis grid, all in [0, 1]; on a clean sweep the reference
/// explains the driven pose (median coherence in the band above 0.9).
#[test]
fn the_analysis_carries_coherence_per_channel() {
    let base = baseline(51);
    let run = loose(&[Part::loose(0.5, 11.0, 0.02)], 52);
    let model = TestBench;
    let mut d = Detector::new(DetectConfig::default());
    let a = d.analyze(&run, std::slice::from_ref(&base), Some(&model)).unwrap();
    assert!(a.coherence_df_hz > 0.0 && a.coherence_df_hz < 0.2, "{}", a.coherence_df_hz);
    let in_band: Vec<f64> = (0..a.coherence.len())
        .filter(|&k| (a.band_hz[0]..=a.band_hz[1]).contains(&(k as f64 * a.coherence_df_hz)))
        .map(|k| a.coherence[k])
        .collect();
    assert!(in_band.len() > 50, "{}", in_band.len());
    assert!(a.coherence.iter().all(|c| (0.0..=1.0 + 1e-9).contains(c)));
    let mut sorted = in_band.clone();
    sorted.sort_by(f64::total_cmp);
    assert!(sorted[sorted.len() / 2] > 0.9, "{sorted:?}");
    assert_eq!(a.phases.len(), a.channels.len());
    for (p, c) in a.phases.iter().zip(&a.channels) {
        assert_eq!(p.name, c.name);
        assert_eq!(p.coherence.len(), a.freq_hz.len(), "{}", p.name);
        assert!(p.coherence.iter().all(|c| (0.0..=1.0 + 1e-9).contains(c)), "{}", p.name);
    }
    let off = Detector::new(DetectConfig { coherence: false, ..DetectConfig::default() }).analyze(&run, &[base], Some(&model)).unwrap();
    assert!(off.coherence.is_empty() && off.coherence_df_hz == 0.0);
}
