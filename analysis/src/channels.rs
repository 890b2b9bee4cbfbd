//! The channel names analysis reads and writes, in one place.
//!
//! Every channel name and prefix the crate uses comes through here (tests aside), taken from
//! the benches' declared channel layout ([`hexbench_core::layout`]), so analysis spells no
//! channel name itself. What a name means (unit, kind) is documented at [`crate::Recording`].

use hexbench_core::layout;

/// Name of the time column of a CSV recording (s; not a channel: the sample rate comes from it).
pub const TIME_COLUMN: &str = "time_s";

/// Prefix of a command channel: `cmd_<dof>` is the commanded motion of pose DOF `<dof>`
/// (relative to the neutral pose); a CSV column with this prefix is a command.
pub const COMMAND_PREFIX: &str = layout::COMMAND_PREFIX;

/// Prefix of a wrench DOF's channel: `wrench_<dof>` is the platform wrench on pose DOF `<dof>`.
pub const WRENCH_PREFIX: &str = layout::WRENCH_PREFIX;

/// Names of the measured pose channels in DOF order (x, y, z in m; roll, pitch, yaw in rad).
pub const POSE_CHANNELS: [&str; 6] = layout::DOF_NAMES;

/// Names of the leg length channels (m), leg 1 first.
pub const LEG_CHANNELS: [&str; 6] = layout::LEG_NAMES;

/// Names given to the wrench DOFs (N for forces, N m for moments), in DOF order: the pose
/// channels' names with [`WRENCH_PREFIX`].
pub const WRENCH_CHANNELS: [&str; 6] = layout::WRENCH_NAMES;

/// Index of the vertical translation `z` in DOF order.
pub const DOF_Z: usize = 2;
/// Index of `roll` (about x) in DOF order.
pub const DOF_ROLL: usize = 3;
/// Index of `pitch` (about y) in DOF order.
pub const DOF_PITCH: usize = 4;

/// Whether a channel named `name` is a command ([`COMMAND_PREFIX`]).
pub fn is_command(name: &str) -> bool {
    name.starts_with(COMMAND_PREFIX)
}

/// The pose DOF a command channel commands: its name without [`COMMAND_PREFIX`] (every
/// leading repetition of it removed; a name without it is returned as it is).
pub fn commanded_dof(command: &str) -> &str {
    command.trim_start_matches(COMMAND_PREFIX)
}

/// The name of the wrench channel of pose DOF `dof` ([`WRENCH_PREFIX`] + `dof`).
pub fn wrench_channel(dof: &str) -> String {
    format!("{WRENCH_PREFIX}{dof}")
}

/// Whether pose DOF `dof` is a translation (x, y or z, in m): a part's apparent mass in it is
/// a mass in kg (in a rotation it is an inertia).
pub fn is_translation(dof: &str) -> bool {
    POSE_CHANNELS[..3].contains(&dof)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_follow_the_prefixes() {
        assert!(is_command("cmd_z") && !is_command("z"));
        assert_eq!(commanded_dof("cmd_roll"), "roll");
        assert_eq!(commanded_dof("z"), "z");
        for (p, w) in POSE_CHANNELS.iter().zip(WRENCH_CHANNELS) {
            assert_eq!(wrench_channel(p), w);
        }
        assert_eq!([POSE_CHANNELS[DOF_Z], POSE_CHANNELS[DOF_ROLL], POSE_CHANNELS[DOF_PITCH]], ["z", "roll", "pitch"]);
        assert!(is_translation("x") && is_translation("z") && !is_translation("yaw") && !is_translation("leg_1"));
    }
}
