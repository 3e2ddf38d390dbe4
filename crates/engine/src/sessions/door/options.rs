//! What an operator may tell a door session (API `"door": {…}` of a session spec): where the
//! handle is and which way to pull, or how wrong the robot's own perception and odometry are
//! when it finds them in the scene; whether to use priors; how soft the arm is.

use serde::{Deserialize, Serialize};

use crate::error::EngineError;

fn default_handle_noise_m() -> f64 {
    0.01
}
fn default_odometry_noise_m() -> f64 {
    0.01
}
fn default_odometry_noise_deg() -> f64 {
    1.0
}
fn default_stiffness() -> f64 {
    0.1
}
fn yes() -> bool {
    true
}

/// Door-session settings; every field has a default.
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct DoorOptions {
    /// The handle's position (world, metres), as an operator picks it in a point cloud; when
    /// absent the scene's handle with perception noise.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub handle_m: Option<[f64; 3]>,
    /// The initial pulling direction (world); when absent the handle's outward direction.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub pull_direction: Option<[f64; 3]>,
    /// Standard deviation of the perceived handle position per axis, metres.
    #[serde(default = "default_handle_noise_m")]
    pub handle_noise_m: f64,
    /// Standard deviation of the base's odometry error after the approach, per axis, metres.
    #[serde(default = "default_odometry_noise_m")]
    pub odometry_noise_m: f64,
    /// Standard deviation of the base's heading error after the approach, degrees.
    #[serde(default = "default_odometry_noise_deg")]
    pub odometry_noise_deg: f64,
    /// Learn priors from earlier openings (the store's and this session's) and use them.
    #[serde(default = "yes")]
    pub priors: bool,
    /// Servo stiffness while pulling, as a fraction of the arm's (0, 1].
    #[serde(default = "default_stiffness")]
    pub stiffness: f64,
}

impl Default for DoorOptions {
    fn default() -> Self {
        DoorOptions {
            handle_m: None,
            pull_direction: None,
            handle_noise_m: default_handle_noise_m(),
            odometry_noise_m: default_odometry_noise_m(),
            odometry_noise_deg: default_odometry_noise_deg(),
            priors: true,
            stiffness: default_stiffness(),
        }
    }
}

impl DoorOptions {
    /// Every field checked, the first bad one named.
    pub fn validate(&self) -> Result<(), EngineError> {
        let bad = |field: &str, reason: String| {
            Err(EngineError::InvalidArgument {
                field: format!("door.{field}"),
                reason,
            })
        };
        for (field, v, max) in [
            ("handle_noise_m", self.handle_noise_m, 0.2),
            ("odometry_noise_m", self.odometry_noise_m, 0.2),
            ("odometry_noise_deg", self.odometry_noise_deg, 20.0),
        ] {
            if !(v.is_finite() && (0.0..=max).contains(&v)) {
                return bad(field, format!("{v} (must be in [0, {max}])"));
            }
        }
        if !(self.stiffness.is_finite() && self.stiffness > 0.0 && self.stiffness <= 1.0) {
            return bad(
                "stiffness",
                format!("{} (must be in (0, 1])", self.stiffness),
            );
        }
        if let Some(h) = self.handle_m
            && !h.iter().all(|v| v.is_finite() && v.abs() < 100.0)
        {
            return bad("handle_m", format!("{h:?} (must be finite, in metres)"));
        }
        if let Some(d) = self.pull_direction {
            let n = d.iter().map(|v| v * v).sum::<f64>().sqrt();
            if !(n.is_finite() && n > 1e-6) {
                return bad(
                    "pull_direction",
                    format!("{d:?} (must be a non-zero vector)"),
                );
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_fill_in_and_bad_fields_are_named() {
        let o: DoorOptions = serde_json::from_str("{}").unwrap();
        assert_eq!(o, DoorOptions::default());
        assert!(o.validate().is_ok());
        let o: DoorOptions = serde_json::from_str(r#"{"stiffness": 1.5}"#).unwrap();
        let e = o.validate().unwrap_err().to_string();
        assert!(e.contains("door.stiffness") && e.contains("(0, 1]"), "{e}");
        let o = DoorOptions {
            pull_direction: Some([0.0; 3]),
            ..DoorOptions::default()
        };
        assert!(
            o.validate()
                .unwrap_err()
                .to_string()
                .contains("pull_direction")
        );
        let e = serde_json::from_str::<DoorOptions>(r#"{"stifness": 0.5}"#).unwrap_err();
        assert!(e.to_string().contains("stifness"), "{e}");
    }
}
