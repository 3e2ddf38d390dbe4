//! Teaching by demonstration (thesis ch. 8), the mathematical foundation: a teacher shows a
//! task several times; the robot filters the tracked signals ([`kalman`]), warps the
//! demonstrations onto a common time base with derivative dynamic time warping ([`dtw`]),
//! learns per time step a Gaussian for every constraint — object positions relative to the
//! end effector and joint angles — whose variance says how strictly the teacher enforced it
//! ([`constraints`], eq. 8.10-8.16), and reproduces the task by mapping each constraint
//! into joint space with damped least squares and multiplying the Gaussians
//! ([`reproduce`], eq. 8.17-8.28). Pure math: no IO, no threads, no robot; the caller
//! supplies recordings and Jacobians.
//!
//! Typical use: build one [`Demonstration`] per recording with the constraint signals side
//! by side ([`Demonstration::object_relative`], [`Demonstration::hstack`]) from tracks
//! smoothed with [`kalman_smooth`], then [`learn_task`] (= [`align_demonstrations`] +
//! [`fit_task_model`]) with one [`ConstraintSpec`] per column range.
//!
//! The tasks of the experiments sit on top: [`task`] fixes the pick-and-place and wipe
//! layouts in the world frame and scores reproductions ([`placement_error_m`],
//! [`wipe_coverage`]); [`generate`] is a seeded human-like teacher whose [`Recording`]s
//! follow the column convention used to store and import demonstrations; [`learn_skill`]
//! runs the whole pipeline on recordings and says when each constraint was enforced
//! ([`Skill::relevance`], [`Skill::tight_phases`]).
//!
//! To reproduce on a real arm, implement [`Kinematics`] and use [`Incremental`] (one step
//! per control cycle, obstacle attractors, orientation hold) or [`plan_global`] (the whole
//! horizon on a sampled roadmap, which escapes the local minima of U-shaped obstacles).
//! [`fit_tpgmm`] is the task-parameterized GMM baseline for comparison.

pub mod constraints;
pub mod demonstration;
pub mod dtw;
pub mod error;
pub mod generate;
pub mod kalman;
pub mod learn;
pub mod plan;
pub mod reproduce;
pub mod skill;
pub mod task;
pub mod tpgmm;

pub use constraints::{
    ConstraintConfig, ConstraintKind, ConstraintModel, ConstraintSpec, SpreadEstimator, TaskModel,
    fit_constraint, fit_task_model,
};
pub use demonstration::{Demonstration, DemonstrationData};
pub use dtw::{
    Alignment, DtwConfig, ReferenceChoice, WarpPath, align_demonstrations, ddtw, ddtw_cost_matrix,
    ddtw_derivatives, dtw_path, medoid,
};
pub use error::{Result, TeachError};
pub use generate::{Recording, TeacherConfig, demonstrate, trim_idle};
pub use kalman::{
    KalmanConfig, KalmanTrack, kalman_filter, kalman_smooth, kalman_smooth_with_gaps,
};
pub use learn::{LearnConfig, LearnedTask, learn_task};
pub use plan::{
    GlobalConfig, GlobalPlan, Incremental, Kinematics, Obstacle, PlannerConfig, plan_global,
    u_shape,
};
pub use reproduce::{
    Gaussian, InformationTerm, ReproductionConfig, RobotState, dls_pseudo_inverse, fuse,
    incremental_step, joint_constraint_displacement, object_constraint_displacement,
    obstacle_attractor, product_of_gaussians, reproduction_step, task_to_joint_dls,
};
pub use skill::{Skill, SkillConfig, learn_skill};
pub use task::{
    Coverage, Layout, LayoutRanges, TaskKind, nominal_layout, placement_error_m, random_layout,
    scale_board, swap_tables, wipe_coverage,
};
pub use tpgmm::{Frame, TpGmm, TpGmmConfig, TpGmmDemo, fit_tpgmm};
