//! What the MJCF files name differently from the robots' definitions (`mantis-robot`): the
//! site at each arm's tool frame.

/// The tool-frame site of `arm` on `robot`, as `models/robots/<robot>.xml` names it.
pub(crate) fn tool_site(robot: &str, arm: &str) -> Option<&'static str> {
    Some(match (robot, arm) {
        ("pr2", "r_arm") => "r_gripper_tool_frame",
        ("pr2", "l_arm") => "l_gripper_tool_frame",
        ("cody", "r_arm") => "r_hook_tip",
        ("cody", "l_arm") => "l_ee",
        ("zora", "arm") => "gripper_tool_frame",
        _ => return None,
    })
}
