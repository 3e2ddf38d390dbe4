//! Demonstrations out of and into Mantis. Teaching demonstrations live in the store as
//! rows of JSON; to learn from them elsewhere, hand them to a colleague or keep them next to
//! a paper they have to leave the store as files, and come back from them unchanged. This
//! crate writes two layouts of a set of demonstrations (`docs/DEMONSTRATIONS.md`):
//!
//! - the **Mantis demonstrations format** (versioned, `manifest.json` + one CSV per
//!   episode), which keeps every number and every extra key of a demonstration and reads
//!   back into a store ([`write_mantis`], [`read_mantis`]);
//! - a **LeRobot v3.0 dataset** (state only, no videos), Parquet files written with the
//!   `arrow`/`parquet` crates, so the demonstrations can train LeRobot policies
//!   ([`write_lerobot`]); its frames are resampled to one rate, as LeRobot requires.
//!
//! It is an IO crate over `mantis-store`'s types; the binary (`mantis store export-demos`,
//! `mantis store import --demo DIR`) is its only user. Files go downward: `error` →
//! `episode` (a demonstration with its extra data, the teaching columns) → `resample`
//! (pure) → `target` (an output folder written aside and moved into place) →
//! `mantis_format`, `lerobot`.

mod episode;
mod error;
mod lerobot;
mod mantis_format;
mod resample;
mod target;

pub use episode::{ACTION_COLUMNS, Episode};
pub use error::{DatasetError, Result};
pub use lerobot::{CHUNKS_SIZE, CODEBASE_VERSION, LerobotOptions, LerobotSummary, write_lerobot};
pub use mantis_format::{
    FORMAT_NAME, FORMAT_VERSION, MANIFEST_FILE, MantisSummary, is_mantis_dataset, read_mantis,
    write_mantis,
};
pub use resample::{default_fps, median_interval_s, resample};
