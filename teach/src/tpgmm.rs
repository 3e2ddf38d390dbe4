//! placeholder
pub struct TpGmmConfig;
pub struct Frame;
pub struct TpGmm;
pub fn fit_tpgmm() {}
