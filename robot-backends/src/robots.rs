//! What the MJCF alone does not say about each robot: base kind, arms and their tool
//! frames (the arms' kinematic chains come from `mantis_math::robots`).

use crate::api::BaseKind;

pub(crate) struct ArmSpec {
    pub arm: &'static str,
    /// Site at the tool frame.
    pub tool_site: &'static str,
    /// `gripper`, `hook`, or `stub` (a bare wrist flange).
    pub tool: &'static str,
}

pub(crate) struct RobotSpec {
    pub base: BaseKind,
    pub arms: &'static [ArmSpec],
}

pub(crate) fn spec(robot: &str) -> Option<RobotSpec> {
    match robot {
        "pr2" => Some(RobotSpec {
            base: BaseKind::Holonomic,
            arms: &[
                ArmSpec {
                    arm: "r_arm",
                    tool_site: "r_gripper_tool_frame",
                    tool: "gripper",
                },
                ArmSpec {
                    arm: "l_arm",
                    tool_site: "l_gripper_tool_frame",
                    tool: "gripper",
                },
            ],
        }),
        "cody" => Some(RobotSpec {
            base: BaseKind::Holonomic,
            arms: &[
                ArmSpec {
                    arm: "r_arm",
                    tool_site: "r_hook_tip",
                    tool: "hook",
                },
                ArmSpec {
                    arm: "l_arm",
                    tool_site: "l_ee",
                    tool: "stub",
                },
            ],
        }),
        "zora" => Some(RobotSpec {
            base: BaseKind::DifferentialDrive,
            arms: &[ArmSpec {
                arm: "arm",
                tool_site: "gripper_tool_frame",
                tool: "gripper",
            }],
        }),
        _ => None,
    }
}

/// Joint speed limits, rad/s or m/s, from the robots' joint tables (PR2 URDF, Schunk LWA);
/// Cody's table has none.
pub(crate) fn max_velocity(robot: &str, joint: &str) -> Option<f64> {
    match robot {
        "pr2" => {
            let j = joint
                .strip_prefix("r_")
                .or_else(|| joint.strip_prefix("l_"))
                .unwrap_or(joint);
            Some(match j {
                "torso_lift_joint" => 0.013,
                "shoulder_pan_joint" => 2.088,
                "shoulder_lift_joint" => 2.082,
                "upper_arm_roll_joint" => 3.27,
                "elbow_flex_joint" => 3.3,
                "forearm_roll_joint" => 3.6,
                "wrist_flex_joint" => 3.078,
                "wrist_roll_joint" => 3.6,
                _ => return None,
            })
        }
        "zora" => joint.strip_prefix("arm_").map(|_| 2.0),
        _ => None,
    }
}

/// Which group a joint belongs to, from its name (arm joints are known from the chains).
pub(crate) fn group_of(joint: &str) -> String {
    let side = if joint.starts_with("r_") {
        "r_"
    } else if joint.starts_with("l_") {
        "l_"
    } else {
        ""
    };
    if joint.starts_with("base_") {
        "base".into()
    } else if joint.contains("torso") {
        "torso".into()
    } else if joint.contains("head") {
        "head".into()
    } else if joint.contains("gripper") || joint.contains("finger") {
        format!("{side}gripper")
    } else {
        format!("{side}arm")
    }
}
