//! Hooks for tests and benchmarks: Python on the simulation thread, and the step rate of a
//! plain Python loop to compare the handle against.

use pyo3::prelude::*;
use pyo3::types::PyDict;

use super::model::Sim;
use crate::BackendError;
use crate::python::py_error;

impl Sim<'_> {
    pub(super) fn exec_python(&mut self, code: &str) -> Result<String, BackendError> {
        let py = self.py;
        let globals = PyDict::new(py);
        let run = || -> PyResult<String> {
            globals.set_item("mujoco", &self.mj)?;
            globals.set_item("np", py.import("numpy")?)?;
            globals.set_item("m", &self.m)?;
            globals.set_item("d", &self.d)?;
            let code = std::ffi::CString::new(code)
                .map_err(|e| pyo3::exceptions::PyValueError::new_err(e.to_string()))?;
            py.run(&code, Some(&globals), None)?;
            match globals.get_item("result")? {
                Some(r) => Ok(r.repr()?.to_string()),
                None => Ok(String::new()),
            }
        };
        run().map_err(|e| py_error(py, e))
    }

    /// Steps/s of a plain Python loop of `mujoco.mj_step(m, d2)` on a copy of the data.
    pub(super) fn python_step_rate(&mut self, steps: usize) -> Result<f64, BackendError> {
        let code = format!(
            "import time, copy\n\
             d2 = copy.copy(d)\n\
             step = mujoco.mj_step\n\
             t0 = time.perf_counter()\n\
             for _ in range({steps}):\n    step(m, d2)\n\
             result = {steps} / (time.perf_counter() - t0)\n"
        );
        let r = self.exec_python(&code)?;
        r.parse::<f64>()
            .map_err(|e| BackendError::invalid("benchmark result", format!("{r}: {e}")))
    }
}
