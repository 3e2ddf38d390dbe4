//! The rigid link: a fixed transform (k = 6).

use crate::pose::Pose;

/// A fixed transform (k = 6).
#[derive(Clone, Debug, PartialEq)]
pub struct Rigid {
    pub pose: Pose,
}

impl Rigid {
    pub fn forward(&self) -> Pose {
        self.pose
    }
}
