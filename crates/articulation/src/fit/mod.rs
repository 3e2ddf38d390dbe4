//! Fitting and selecting a link model for one track (sec. 4.1.1, eq. 4.34-4.35), by concept:
//! MLESAC ([`mlesac`]), the screw travel check ([`travel`]), fitting one candidate
//! ([`candidates`]), selection by BIC ([`select`]) and the `fit` JSON ([`report`]). Each file
//! imports only those before it in that order.

mod candidates;
mod mlesac;
mod report;
mod select;
#[cfg(test)]
mod tests;
mod travel;

pub use candidates::fit_model;
pub use report::{CandidateReport, FitReport, fit_and_report, fit_report};
pub use select::{Candidate, fit_and_select};
pub(crate) use select::{fit_all, select, selection_score};
#[cfg(test)]
pub(crate) use travel::{MIN_SCREW_TRAVEL_SIGMAS, screw_travel_bound_m};
