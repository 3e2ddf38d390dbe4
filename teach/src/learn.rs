//! The learning phase of sec. 8.1.1 in one call: align the demonstrations with DDTW, then
//! fit every constraint on the common time base. Filter raw tracks with
//! [`crate::kalman_smooth`] *before* building the constraint signals.

use serde::{Deserialize, Serialize};

use crate::constraints::{ConstraintConfig, ConstraintSpec, TaskModel, fit_task_model};
use crate::demonstration::Demonstration;
use crate::dtw::{Alignment, DtwConfig, ReferenceChoice, align_demonstrations};
use crate::error::Result;

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct LearnConfig {
    pub reference: ReferenceChoice,
    pub dtw: DtwConfig,
    pub constraints: ConstraintConfig,
}

impl Default for LearnConfig {
    fn default() -> Self {
        Self {
            reference: ReferenceChoice::Medoid,
            dtw: DtwConfig::default(),
            constraints: ConstraintConfig::default(),
        }
    }
}

impl LearnConfig {
    pub fn validate(&self) -> Result<()> {
        self.dtw.validate()?;
        self.constraints.validate()
    }
}

/// The learned task and the alignment it was learned from (for inspection and plots).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct LearnedTask {
    pub alignment: Alignment,
    pub model: TaskModel,
}

pub fn learn_task(
    demos: &[Demonstration],
    specs: &[ConstraintSpec],
    config: &LearnConfig,
) -> Result<LearnedTask> {
    config.validate()?;
    let alignment = align_demonstrations(demos, config.reference, &config.dtw)?;
    let model = fit_task_model(&alignment.aligned, specs, &config.constraints)?;
    Ok(LearnedTask { alignment, model })
}
