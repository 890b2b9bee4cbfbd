//! The declared channel layout of each bench: what a recording of it holds.
//!
//! One `const` table per bench lists its measured channels in the order of a sample row (the
//! simulator's `RunOutput::channels`, the bench link's WELCOME channel list and SAMPLES rows):
//! name, unit, kind, the leg or DOF it belongs to, the sensor's resolution and the index in
//! the row. The commanded motion ([`COMMANDS`], `cmd_x .. cmd_yaw`) is the same on every
//! bench, and so are the wrench channels analysis derives ([`WRENCH`], `wrench_x ..`).
//! Nothing else spells a channel's name or computes its index: ask the table
//! ([`BenchLayout::span`], [`BenchLayout::find`]).
//!
//! | bench | row |
//! |---|---|
//! | [`PNEUMATIC`] | `leg_1..6` (m), `pressure_1..6` (Pa, gauge), `x y z` (m) `roll pitch yaw` (rad) |
//! | [`ELECTRIC`] | `leg_1..6` (m), `current_a_1..6`, `current_b_1..6` (A), pose, `current_q_1..6` (A, drive telemetry) |

use core::ops::Range;

/// What a channel holds.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum ChannelKind {
    /// A leg length, in m (a length sensor or a motor encoder through the screw).
    Leg,
    /// A reading of the actuators the bench's control drives and its abort band watches: a
    /// muscle's gauge pressure (Pa), a motor's phase current (A).
    Actuator,
    /// The measured pose: forward kinematics of the measured legs (x, y, z in m; roll, pitch,
    /// yaw in rad, Cardan angles of the platform).
    Pose,
    /// A value the drive computes and reports, not a sensor of its own (the electric drive's
    /// q-axis current `I_q`, averaged over each sample period).
    Telemetry,
    /// The commanded motion per DOF, relative to the neutral pose (`cmd_x .. cmd_yaw`).
    Command,
    /// A component of the platform wrench `J^T F` that analysis derives from the legs and the
    /// force channels (`wrench_x .. wrench_yaw`; N and N m). Never recorded.
    Wrench,
}

/// One channel of a layout.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ChannelSpec {
    /// Name, e.g. `leg_1`, `pressure_3`, `z`, `cmd_z`.
    pub name: &'static str,
    /// SI unit: `m`, `rad`, `Pa`, `A`, `N`, `N m`.
    pub unit: &'static str,
    /// What it holds.
    pub kind: ChannelKind,
    /// Position: in the bench's sample row for measured channels, in the command list for
    /// commands, the DOF for wrench channels.
    pub index: usize,
    /// The leg (0-based, `leg_1` is 0) or the DOF (pose order x, y, z, roll, pitch, yaw) the
    /// channel belongs to.
    pub axis: usize,
    /// Quantisation step of the sensor at the bench's default parameters, in `unit`: every
    /// reading is an integer multiple of it. `None`: no such lattice (a derived or averaged
    /// value, or an encoder whose zero is not at 0 m).
    pub resolution: Option<f64>,
}

/// A run of consecutive channels in a sample row: `start .. start + len`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Span {
    /// Index of the first channel.
    pub start: usize,
    /// Channels in the run (0 when the bench has none of that kind).
    pub len: usize,
}

impl Span {
    /// One past the last index.
    pub const fn end(&self) -> usize {
        self.start + self.len
    }

    /// The indices as a range, to slice a sample row.
    pub const fn range(&self) -> Range<usize> {
        self.start..self.start + self.len
    }

    /// The row index of the `i`-th channel of the run.
    ///
    /// # Panics
    /// When `i` is not below [`Span::len`].
    pub const fn at(&self, i: usize) -> usize {
        assert!(i < self.len, "channel index out of its span");
        self.start + i
    }

    /// The `k`-th group of six consecutive channels, one per leg, of a span that holds several
    /// (the electric bench's actuators: phase `a` of every leg, then phase `b`).
    ///
    /// # Panics
    /// When the span has no `k`-th group of six.
    pub const fn group(&self, k: usize) -> Span {
        assert!((k + 1) * LEGS <= self.len, "group of six out of its span");
        Span { start: self.start + k * LEGS, len: LEGS }
    }
}

/// Legs of a hexapod: channels per per-leg group.
pub const LEGS: usize = 6;

/// The declared channels of one bench model.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BenchLayout {
    /// The model's name in the job spec (`bench.model`) and the link's WELCOME frame.
    pub model: &'static str,
    /// Measured channels in sample-row order (`channels[k].index == k`).
    pub channels: &'static [ChannelSpec],
    /// The kind of channel analysis turns into leg forces: the pressures (through the muscle
    /// model) on the pneumatic bench, the drive's `I_q` telemetry on the electric one.
    pub force_kind: ChannelKind,
}

impl BenchLayout {
    /// Measured channels per sample.
    pub const fn len(&self) -> usize {
        self.channels.len()
    }

    /// Whether the layout declares no channel.
    pub const fn is_empty(&self) -> bool {
        self.channels.is_empty()
    }

    /// Where the channels of one kind sit in the row (they are consecutive; an empty span at
    /// the end of the row when there are none).
    pub const fn span(&self, kind: ChannelKind) -> Span {
        let mut k = 0;
        while k < self.channels.len() && self.channels[k].kind as u8 != kind as u8 {
            k += 1;
        }
        let start = k;
        while k < self.channels.len() && self.channels[k].kind as u8 == kind as u8 {
            k += 1;
        }
        Span { start, len: k - start }
    }

    /// The leg lengths, `leg_1..6`.
    pub const fn legs(&self) -> Span {
        self.span(ChannelKind::Leg)
    }

    /// The actuator readings (pressures or phase currents) the abort band applies to.
    pub const fn actuators(&self) -> Span {
        self.span(ChannelKind::Actuator)
    }

    /// The measured pose, `x .. yaw`.
    pub const fn pose(&self) -> Span {
        self.span(ChannelKind::Pose)
    }

    /// The drive telemetry (none on the pneumatic bench).
    pub const fn telemetry(&self) -> Span {
        self.span(ChannelKind::Telemetry)
    }

    /// The channels analysis computes the leg forces from ([`BenchLayout::force_kind`]).
    pub const fn forces(&self) -> Span {
        self.span(self.force_kind)
    }

    /// The sensor resolution the layout declares for the channels of one kind (the first such
    /// channel's; every channel of a group shares it). `None` when the bench has no channel of
    /// that kind or they are not quantised: a bench's default sensor parameters take it from here.
    pub const fn resolution(&self, kind: ChannelKind) -> Option<f64> {
        let s = self.span(kind);
        if s.len == 0 { None } else { self.channels[s.start].resolution }
    }

    /// The channels of a span, e.g. `layout.of(layout.forces())`.
    pub fn of(&self, span: Span) -> &'static [ChannelSpec] {
        &self.channels[span.range()]
    }

    /// A measured channel by name.
    pub fn find(&self, name: &str) -> Option<&'static ChannelSpec> {
        self.channels.iter().find(|c| c.name == name)
    }

    /// The channel names in row order.
    pub fn names(&self) -> impl Iterator<Item = &'static str> + use<> {
        self.channels.iter().map(|c| c.name)
    }
}

/// The DOF names in pose order: the measured pose's channels.
pub const DOF_NAMES: [&str; 6] = ["x", "y", "z", "roll", "pitch", "yaw"];
/// The DOF units in pose order.
pub const DOF_UNITS: [&str; 6] = ["m", "m", "m", "rad", "rad", "rad"];
/// The leg length channels.
pub const LEG_NAMES: [&str; 6] = ["leg_1", "leg_2", "leg_3", "leg_4", "leg_5", "leg_6"];
/// The prefix of the command channels.
pub const COMMAND_PREFIX: &str = "cmd_";
/// The command channels in DOF order.
pub const COMMAND_NAMES: [&str; 6] = ["cmd_x", "cmd_y", "cmd_z", "cmd_roll", "cmd_pitch", "cmd_yaw"];
/// The prefix of the derived wrench channels.
pub const WRENCH_PREFIX: &str = "wrench_";
/// The wrench channels in DOF order.
pub const WRENCH_NAMES: [&str; 6] = ["wrench_x", "wrench_y", "wrench_z", "wrench_roll", "wrench_pitch", "wrench_yaw"];
/// Units of the wrench: forces along x, y, z, moments about them.
pub const WRENCH_UNITS: [&str; 6] = ["N", "N", "N", "N m", "N m", "N m"];

const PRESSURE_NAMES: [&str; 6] = ["pressure_1", "pressure_2", "pressure_3", "pressure_4", "pressure_5", "pressure_6"];
const CURRENT_A_NAMES: [&str; 6] = ["current_a_1", "current_a_2", "current_a_3", "current_a_4", "current_a_5", "current_a_6"];
const CURRENT_B_NAMES: [&str; 6] = ["current_b_1", "current_b_2", "current_b_3", "current_b_4", "current_b_5", "current_b_6"];
const CURRENT_Q_NAMES: [&str; 6] = ["current_q_1", "current_q_2", "current_q_3", "current_q_4", "current_q_5", "current_q_6"];

/// Six channels of one kind, one per leg or DOF.
#[derive(Clone, Copy)]
struct Group {
    names: [&'static str; 6],
    units: [&'static str; 6],
    kind: ChannelKind,
    resolution: Option<f64>,
}

const fn per_leg(names: [&'static str; 6], unit: &'static str, kind: ChannelKind, resolution: Option<f64>) -> Group {
    Group { names, units: [unit; 6], kind, resolution }
}

const POSE: Group = Group { names: DOF_NAMES, units: DOF_UNITS, kind: ChannelKind::Pose, resolution: None };

/// The rows of a table: the groups one after the other, indexed in order.
const fn table<const N: usize>(groups: &[Group]) -> [ChannelSpec; N] {
    let mut out = [ChannelSpec { name: "", unit: "", kind: ChannelKind::Leg, index: 0, axis: 0, resolution: None }; N];
    let mut k = 0;
    let mut g = 0;
    while g < groups.len() {
        let mut i = 0;
        while i < 6 {
            let gr = &groups[g];
            out[k] = ChannelSpec { name: gr.names[i], unit: gr.units[i], kind: gr.kind, index: k, axis: i, resolution: gr.resolution };
            k += 1;
            i += 1;
        }
        g += 1;
    }
    assert!(k == N, "a table's length is six channels per group");
    out
}

/// The pneumatic bench's row (seed 001): legs (1 um length sensors), gauge pressures
/// (10 Pa), measured pose.
pub const PNEUMATIC_CHANNELS: [ChannelSpec; 18] =
    table(&[per_leg(LEG_NAMES, "m", ChannelKind::Leg, Some(1e-6)), per_leg(PRESSURE_NAMES, "Pa", ChannelKind::Actuator, Some(10.0)), POSE]);

/// The electric bench's row (seed 000): legs from the motor encoders (a lattice from each
/// leg's zero length, not from 0 m), the phase currents `a` and `b` (1 mA), the measured pose
/// and the drive's `I_q` telemetry (an average over each sample period).
pub const ELECTRIC_CHANNELS: [ChannelSpec; 30] = table(&[
    per_leg(LEG_NAMES, "m", ChannelKind::Leg, None),
    per_leg(CURRENT_A_NAMES, "A", ChannelKind::Actuator, Some(1e-3)),
    per_leg(CURRENT_B_NAMES, "A", ChannelKind::Actuator, Some(1e-3)),
    POSE,
    per_leg(CURRENT_Q_NAMES, "A", ChannelKind::Telemetry, None),
]);

/// The pneumatic muscle hexapod (seed 001).
pub const PNEUMATIC: BenchLayout = BenchLayout { model: "pneumatic", channels: &PNEUMATIC_CHANNELS, force_kind: ChannelKind::Actuator };

/// The electric stepper hexapod (seed 000).
pub const ELECTRIC: BenchLayout = BenchLayout { model: "electric", channels: &ELECTRIC_CHANNELS, force_kind: ChannelKind::Telemetry };

/// Every bench model's layout.
pub const BENCHES: [&BenchLayout; 2] = [&PNEUMATIC, &ELECTRIC];

/// The commanded motion, the same on every bench: per DOF, relative to the neutral pose.
pub const COMMANDS: [ChannelSpec; 6] =
    table(&[Group { names: COMMAND_NAMES, units: DOF_UNITS, kind: ChannelKind::Command, resolution: None }]);

/// The platform wrench analysis derives (`J^T F`), in DOF order.
pub const WRENCH: [ChannelSpec; 6] =
    table(&[Group { names: WRENCH_NAMES, units: WRENCH_UNITS, kind: ChannelKind::Wrench, resolution: None }]);

/// The layout of a bench model by its name (`pneumatic`, `electric`).
pub fn bench(model: &str) -> Option<&'static BenchLayout> {
    BENCHES.into_iter().find(|b| b.model == model)
}

/// The DOF a command channel drives (`cmd_z` -> 2).
pub fn command_dof(name: &str) -> Option<usize> {
    COMMAND_NAMES.iter().position(|c| *c == name)
}

/// The DOF of a wrench channel (`wrench_roll` -> 3).
pub fn wrench_dof(name: &str) -> Option<usize> {
    WRENCH_NAMES.iter().position(|c| *c == name)
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::collections::HashSet;
    use std::format;

    fn every_table() -> [(&'static str, &'static [ChannelSpec]); 4] {
        [("pneumatic", PNEUMATIC.channels), ("electric", ELECTRIC.channels), ("commands", &COMMANDS), ("wrench", &WRENCH)]
    }

    #[test]
    fn every_table_is_dense_unique_and_has_units() {
        for (what, t) in every_table() {
            let mut names = HashSet::new();
            for (k, c) in t.iter().enumerate() {
                assert_eq!(c.index, k, "{what}: {} is at {k}", c.name);
                assert!(names.insert(c.name), "{what}: {} twice", c.name);
                assert!(!c.name.is_empty() && !c.unit.is_empty(), "{what}: channel {k}");
                assert!(c.axis < 6, "{what}: {}", c.name);
                assert!(c.resolution.is_none_or(|r| r.is_finite() && r > 0.0), "{what}: {}", c.name);
            }
        }
    }

    #[test]
    fn no_name_is_shared_between_measured_commands_and_wrench() {
        for b in BENCHES {
            let mut names: HashSet<&str> = b.names().collect();
            for c in COMMANDS.iter().chain(&WRENCH) {
                assert!(names.insert(c.name), "{}: {}", b.model, c.name);
            }
        }
    }

    #[test]
    fn each_kind_is_one_run_and_every_channel_is_in_one() {
        for b in BENCHES {
            let kinds = [ChannelKind::Leg, ChannelKind::Actuator, ChannelKind::Pose, ChannelKind::Telemetry];
            let mut covered = 0;
            for kind in kinds {
                let s = b.span(kind);
                covered += s.len;
                assert_eq!(b.channels.iter().filter(|c| c.kind == kind).count(), s.len, "{}: {kind:?} not consecutive", b.model);
                assert!(b.of(s).iter().all(|c| c.kind == kind));
            }
            assert_eq!(covered, b.len(), "{}: a channel of another kind", b.model);
            assert!(b.channels.iter().all(|c| !matches!(c.kind, ChannelKind::Command | ChannelKind::Wrench)));
        }
    }

    #[test]
    fn legs_and_pose_are_six_in_order() {
        for b in BENCHES {
            let (legs, pose) = (b.of(b.legs()), b.of(b.pose()));
            assert_eq!(legs.len(), 6, "{}", b.model);
            assert_eq!(pose.len(), 6, "{}", b.model);
            for i in 0..6 {
                assert_eq!(legs[i].name, format!("leg_{}", i + 1));
                assert_eq!((legs[i].unit, legs[i].axis), ("m", i));
                assert_eq!((pose[i].name, pose[i].unit, pose[i].axis), (DOF_NAMES[i], DOF_UNITS[i], i));
            }
            assert_eq!(b.forces().len, 6, "{}: one force channel per leg", b.model);
            assert!(b.of(b.forces()).iter().enumerate().all(|(i, c)| c.axis == i));
            assert_eq!(bench(b.model), Some(b));
        }
        assert_eq!(bench("hydraulic"), None);
    }

    #[test]
    fn the_rows_are_the_ones_every_recording_has() {
        // Hand-checked against the recordings the benches wrote before the table existed.
        assert_eq!(PNEUMATIC.len(), 18);
        assert_eq!((PNEUMATIC.actuators(), PNEUMATIC.pose()), (Span { start: 6, len: 6 }, Span { start: 12, len: 6 }));
        assert_eq!(PNEUMATIC.telemetry(), Span { start: 18, len: 0 });
        assert_eq!(PNEUMATIC.find("pressure_3").map(|c| (c.index, c.unit, c.resolution)), Some((8, "Pa", Some(10.0))));
        assert_eq!(PNEUMATIC.find("leg_1").and_then(|c| c.resolution), Some(1e-6));
        assert_eq!(ELECTRIC.len(), 30);
        assert_eq!((ELECTRIC.actuators(), ELECTRIC.pose()), (Span { start: 6, len: 12 }, Span { start: 18, len: 6 }));
        assert_eq!(ELECTRIC.forces(), Span { start: 24, len: 6 });
        assert_eq!(ELECTRIC.find("current_b_1").map(|c| (c.index, c.axis)), Some((12, 0)));
        assert_eq!(ELECTRIC.find("pressure_1"), None);
        assert_eq!(ELECTRIC.pose().at(2), 20);
        assert_eq!(PNEUMATIC.pose().range(), 12..18);
    }

    #[test]
    fn commands_and_wrench_by_name() {
        assert_eq!(command_dof("cmd_z"), Some(2));
        assert_eq!(command_dof("z"), None);
        assert_eq!(wrench_dof("wrench_roll"), Some(3));
        for d in 0..6 {
            assert_eq!(COMMANDS[d].name, format!("{COMMAND_PREFIX}{}", DOF_NAMES[d]));
            assert_eq!(WRENCH[d].name, format!("{WRENCH_PREFIX}{}", DOF_NAMES[d]));
            assert_eq!(COMMANDS[d].unit, DOF_UNITS[d]);
        }
        assert_eq!((WRENCH[2].unit, WRENCH[5].unit), ("N", "N m"));
    }

    #[test]
    fn groups_of_six_and_resolutions() {
        let act = ELECTRIC.actuators();
        assert_eq!((act.group(0), act.group(1)), (Span { start: 6, len: 6 }, Span { start: 12, len: 6 }));
        assert_eq!(ELECTRIC.channels[act.group(1).at(0)].name, "current_b_1");
        assert_eq!(PNEUMATIC.pose().group(0), PNEUMATIC.pose());
        assert_eq!(PNEUMATIC.resolution(ChannelKind::Leg), Some(1e-6));
        assert_eq!(PNEUMATIC.resolution(ChannelKind::Actuator), Some(10.0));
        assert_eq!(PNEUMATIC.resolution(ChannelKind::Telemetry), None);
        assert_eq!(ELECTRIC.resolution(ChannelKind::Actuator), Some(1e-3));
        assert_eq!(ELECTRIC.resolution(ChannelKind::Leg), None);
    }

    #[test]
    #[should_panic(expected = "group of six out of its span")]
    fn a_span_refuses_a_group_past_its_end() {
        let _ = ELECTRIC.actuators().group(2);
    }

    #[test]
    #[should_panic(expected = "out of its span")]
    fn a_span_refuses_an_index_past_its_end() {
        let _ = PNEUMATIC.legs().at(6);
    }
}
