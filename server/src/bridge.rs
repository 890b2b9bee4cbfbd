//! The glue between simulator and analysis: recordings and the bench model analysis is given.
//!
//! Only the bench's own sensors cross over: leg lengths, actuator readings, the measured pose
//! and the commanded excitation. Simulator truth never does.

use hexbench_analysis::{BenchModel, Channel, Recording};
use hexbench_sim::electric::ElectricBench;
use hexbench_sim::pneumatic::PneumaticBench;
use hexbench_sim::{Bench, Pose, RunOutput};

/// A simulated run as a recording (measured channels and commands only).
pub fn recording_of(run: &RunOutput) -> Recording {
    let conv = |s: &hexbench_sim::Signal| Channel::new(s.name.clone(), s.unit.clone(), s.samples.clone());
    Recording {
        sample_rate_hz: run.sample_rate_hz,
        channels: run.channels.iter().map(conv).collect(),
        commands: run.commands.iter().map(conv).collect(),
    }
}

/// The analysis model of a job's bench.
pub fn model_of(bench: &Bench) -> Box<dyn BenchModel + Send + Sync> {
    match bench {
        Bench::Pneumatic(b) => Box::new(PneumaticModel::new((**b).clone())),
        Bench::Electric(b) => Box::new(ElectricModel::new((**b).clone())),
    }
}

/// What analysis knows of the electric bench: the current-derived leg force `K_m I_q K_w`
/// (`I_q` as the drive reports it, averaged over each sample period), the rotor's reflected
/// inertia and the kinematic Jacobian. Detent and friction are not modelled.
#[derive(Debug, Clone)]
pub struct ElectricModel {
    bench: ElectricBench,
}

impl ElectricModel {
    /// The model of a bench.
    pub fn new(bench: ElectricBench) -> Self {
        Self { bench }
    }
}

impl BenchModel for ElectricModel {
    fn actuator_channels(&self) -> Vec<String> {
        (1..=6).map(|i| format!("current_q_{i}")).collect()
    }

    fn leg_forces_n(&self, _legs_m: &[f64; 6], actuator: &[f64], out: &mut [f64; 6]) {
        for i in 0..6 {
            out[i] = self.bench.leg_force_from_iq_n(actuator[i]);
        }
    }

    fn jacobian(&self, pose: &[f64; 6]) -> nalgebra::Matrix6<f64> {
        self.bench.hexapod().jacobian(&Pose::from_row_slice(pose))
    }

    /// The rotor's reflected inertia `J K_w^2` (6.9e5 kg per leg by default): the drive force
    /// `K_m I_q K_w` mostly accelerates the rotor, not the platform.
    fn axial_inertia_kg(&self) -> [f64; 6] {
        [self.bench.params().drive.reflected_inertia_kg(); 6]
    }
}

/// What analysis knows of the pneumatic bench: eq. 15 and the kinematic Jacobian.
#[derive(Debug, Clone)]
pub struct PneumaticModel {
    bench: PneumaticBench,
}

impl PneumaticModel {
    /// The model of a bench.
    pub fn new(bench: PneumaticBench) -> Self {
        Self { bench }
    }
}

impl BenchModel for PneumaticModel {
    fn actuator_channels(&self) -> Vec<String> {
        (1..=6).map(|i| format!("pressure_{i}")).collect()
    }

    fn leg_forces_n(&self, legs_m: &[f64; 6], actuator: &[f64], out: &mut [f64; 6]) {
        for i in 0..6 {
            // A muscle pulls: the axial force pushing the platform is minus the pull.
            out[i] = -self.bench.muscle_pull_n(legs_m[i], actuator[i]);
        }
    }

    fn jacobian(&self, pose: &[f64; 6]) -> nalgebra::Matrix6<f64> {
        self.bench.hexapod().jacobian(&Pose::from_row_slice(pose))
    }
}

/// The sensor resolution of each recorded channel of a bench, by channel name (`None`: not
/// quantised), for the store's lossless integer coding.
///
/// LAYOUT: the one place that knows which channels are quantised and by how much; the declared
/// channel layout of each bench (hexbench-core, issue 17 item 1) replaces this function.
pub fn sensor_resolution(bench: &Bench) -> impl Fn(&str) -> Option<f64> + use<> {
    let (leg_step, pressure_step) = match bench.as_pneumatic() {
        Some(b) => (Some(b.params().sensors.leg_resolution_m), Some(b.params().sensors.pressure_resolution_pa)),
        None => (None, None),
    };
    move |name: &str| {
        if name.starts_with("leg_") {
            leg_step
        } else if name.starts_with("pressure_") {
            pressure_step
        } else {
            None
        }
    }
}
