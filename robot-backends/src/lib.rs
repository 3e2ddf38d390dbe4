//! Robot backends: MuJoCo through pyo3 on one simulation thread, robot and scene models, sensors, faults.

pub mod api;
