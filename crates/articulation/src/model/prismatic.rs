//! The prismatic link: translation along a unit axis from an origin pose (eq. 4.18-4.19).

use nalgebra::Vector3;

use crate::pose::{Observation, Pose};

/// Translation along a unit axis from an origin pose: f(q) = (origin + q·axis, R_origin) (k = 9).
#[derive(Clone, Debug, PartialEq)]
pub struct Prismatic {
    pub origin: Pose,
    pub axis: Vector3<f64>,
}

impl Prismatic {
    pub fn forward(&self, q: f64) -> Pose {
        Pose::new(
            self.origin.translation_m + self.axis * q,
            self.origin.rotation,
        )
    }

    pub fn inverse(&self, z: &Observation) -> f64 {
        self.axis.dot(&(z.position_m - self.origin.translation_m))
    }

    /// Move the origin to the point of the axis at configuration `q`.
    #[must_use]
    pub fn shifted(&self, q: f64) -> Self {
        Self {
            origin: self.forward(q),
            axis: self.axis,
        }
    }
}
