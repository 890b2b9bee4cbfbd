//! The glue between simulator and analysis: recordings and the bench model analysis is given.
//!
//! Only the bench's own sensors cross over: leg lengths, actuator readings, the measured pose
//! and the commanded excitation. Simulator truth never does.

use hexbench_analysis::{BenchModel, Channel, PlatformReaction, Recording};
use hexbench_core::layout::ChannelKind;
use hexbench_sim::electric::ElectricBench;
use hexbench_sim::pneumatic::PneumaticBench;
use hexbench_sim::{Bench, Payload, Pose, RunOutput};

/// A simulated run as a recording (measured channels and commands only).
pub fn recording_of(run: &RunOutput) -> Recording {
    let conv = |s: &hexbench_sim::Signal| Channel::new(s.name.clone(), s.unit.clone(), s.samples.clone());
    Recording {
        sample_rate_hz: run.sample_rate_hz,
        channels: run.channels.iter().map(conv).collect(),
        commands: run.commands.iter().map(conv).collect(),
    }
}

/// [`recording_of`] without copying: the samples move out of `run`, whose signals keep their
/// names and units with no samples (what is left of it: whether it completed, its stats).
pub fn take_recording(run: &mut RunOutput) -> Recording {
    let conv = |s: &mut hexbench_sim::Signal| Channel::new(s.name.clone(), s.unit.clone(), std::mem::take(&mut s.samples));
    Recording {
        sample_rate_hz: run.sample_rate_hz,
        channels: run.channels.iter_mut().map(conv).collect(),
        commands: run.commands.iter_mut().map(conv).collect(),
    }
}

/// The channels a bench's leg forces are computed from, leg by leg (its layout's force kind:
/// the pressures, or the drive's `I_q` telemetry).
fn force_channels(layout: &hexbench_core::BenchLayout) -> Vec<String> {
    layout.of(layout.forces()).iter().map(|c| c.name.to_owned()).collect()
}

/// The analysis model of a job's bench, carrying `payload` (the job's declared rigid payload:
/// the pneumatic model then knows the platform's own reaction; see
/// [`PneumaticModel::with_payload`]).
pub fn model_of(bench: &Bench, payload: Option<&Payload>) -> Box<dyn BenchModel + Send + Sync> {
    match bench {
        Bench::Pneumatic(b) => Box::new(match payload {
            Some(p) => PneumaticModel::with_payload((**b).clone(), p),
            None => PneumaticModel::new((**b).clone()),
        }),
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
        force_channels(&hexbench_core::layout::ELECTRIC)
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

    fn platform_radius_m(&self) -> f64 {
        self.bench.hexapod().geometry().platform_radius_m
    }
}

/// What analysis knows of the pneumatic bench: eq. 15 and the kinematic Jacobian, the
/// platform's radius and, with the payload the job declares, the platform's own reaction (the
/// plate's and the rigid payload's inertia, the muscles' viscous damping and the centre spring,
/// none of which the pressures measure).
#[derive(Debug, Clone)]
pub struct PneumaticModel {
    bench: PneumaticBench,
    reaction: Option<PlatformReaction>,
}

impl PneumaticModel {
    /// The model of a bench, without a payload (its reaction unknown).
    pub fn new(bench: PneumaticBench) -> Self {
        Self { bench, reaction: None }
    }

    /// The model of a bench carrying the rigid body of `payload` (its declared mass, centre of
    /// gravity and inertia; the loose parts are not in it).
    pub fn with_payload(bench: PneumaticBench, payload: &Payload) -> Self {
        let [mass, damping, stiffness] = bench.passive_reaction(payload);
        Self { bench, reaction: Some(PlatformReaction { mass, damping, stiffness }) }
    }
}

impl BenchModel for PneumaticModel {
    fn actuator_channels(&self) -> Vec<String> {
        force_channels(&hexbench_core::layout::PNEUMATIC)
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

    fn platform_radius_m(&self) -> f64 {
        self.bench.hexapod().geometry().platform_radius_m
    }

    fn platform_reaction(&self) -> Option<PlatformReaction> {
        self.reaction
    }
}

/// The sensor resolution of each recorded channel of a bench, by channel name (`None`: not
/// quantised), for the store's lossless integer coding. Which channels are quantised comes
/// from the bench's declared layout (their [`ChannelKind`]); the step from the bench's own
/// sensor parameters (a job may change them). The electric bench's channels are stored
/// unquantised (its encoder steps start from each leg's zero length, not from 0 m).
pub fn sensor_resolution(bench: &Bench) -> impl Fn(&str) -> Option<f64> + use<> {
    let layout = bench.layout();
    let (leg_step, actuator_step) = match bench.as_pneumatic() {
        Some(b) => (Some(b.params().sensors.leg_resolution_m), Some(b.params().sensors.pressure_resolution_pa)),
        None => (None, None),
    };
    move |name: &str| match layout.find(name).map(|c| c.kind) {
        Some(ChannelKind::Leg) => leg_step,
        Some(ChannelKind::Actuator) => actuator_step,
        _ => None,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn leg_forces_come_from_the_pressures_or_the_drive_telemetry() {
        let p = force_channels(&hexbench_core::layout::PNEUMATIC);
        assert_eq!(p, ["pressure_1", "pressure_2", "pressure_3", "pressure_4", "pressure_5", "pressure_6"]);
        let e = force_channels(&hexbench_core::layout::ELECTRIC);
        assert_eq!(e, ["current_q_1", "current_q_2", "current_q_3", "current_q_4", "current_q_5", "current_q_6"]);
    }
}
