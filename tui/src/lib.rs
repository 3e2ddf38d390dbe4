//! The operator console of Mantis: a ratatui front end over the actions engine. It opens a
//! teleop session on the chosen robot and scene and shows every session the engine runs
//! (including those started over HTTP in the same process): the robot's joints between
//! their limits, base and tool poses, sessions with their progress, learned models and
//! results, and a log. Keys follow common robot-teleop habits (w/s/a/d/r/f translate the
//! tool, u/o/i/k/j/l rotate it, arrows drive the base, SPACE is the emergency stop); the
//! `:` prompt reaches every engine action. Keys become [`app::Effect`]s that the loop in
//! [`run`] spawns, so the screen keeps redrawing while the engine works.

pub mod app;
pub mod keymap;
pub mod panes;
pub mod prompt;
mod run;
pub mod ui;

pub use app::{App, Effect, Mode, Reply, ServeStatus};
pub use run::{RunOptions, RunStats, TuiError, run, run_terminal};

// Re-exported so callers (and the end-to-end tests of the root package) name the same
// versions the console is built with.
pub use crossterm;
pub use ratatui;
