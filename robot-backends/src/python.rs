//! Starting the embedded interpreter from the project's venv, and turning Python
//! exceptions into [`BackendError`]s. The bottom layer of the backend: it depends on nothing
//! else of it.

use std::ffi::CString;
use std::path::PathBuf;
use std::sync::OnceLock;

use pyo3::prelude::*;

use crate::BackendError;

/// The venv in use: `MANTIS_VENV` at run time, else the one baked in at build time.
pub fn venv_path() -> PathBuf {
    std::env::var_os("MANTIS_VENV")
        .map_or_else(|| PathBuf::from(env!("MANTIS_VENV_DEFAULT")), PathBuf::from)
}

const WARNING_HOOK: &str = r#"
import sys, types, threading, mujoco
_m = types.ModuleType("_mantis_warnings")
_m.latest = {}
def _hook(msg):
    log = _m.latest.setdefault(threading.get_ident(), [])
    log.append(str(msg))
    del log[:-5]
_m.hook = _hook
def _take():
    return _m.latest.pop(threading.get_ident(), [])
_m.take = _take
sys.modules["_mantis_warnings"] = _m
mujoco.set_mju_user_warning(_hook)
"#;

/// MuJoCo warnings raised on the calling thread since the last call (newest last).
pub(crate) fn take_warnings(py: Python<'_>) -> Vec<String> {
    py.import("_mantis_warnings")
        .and_then(|m| m.call_method0("take"))
        .and_then(|l| l.extract())
        .unwrap_or_default()
}

/// [`BackendError::PythonEnvironment`] with `detail` squeezed onto one line and the command
/// that repairs the venv.
fn environment_error(detail: impl AsRef<str>) -> BackendError {
    let detail = detail
        .as_ref()
        .split_whitespace()
        .collect::<Vec<_>>()
        .join(" ");
    BackendError::PythonEnvironment {
        detail,
        fix: "scripts/dev setup".to_string(),
    }
}

static READY: OnceLock<Result<(), BackendError>> = OnceLock::new();

/// Starts the interpreter once per process, checks that `mujoco` and `numpy` import, and
/// leaves the GIL released so any thread may attach.
pub(crate) fn ensure_interpreter() -> Result<(), BackendError> {
    READY.get_or_init(start).clone()
}

fn start() -> Result<(), BackendError> {
    let venv = venv_path();
    let python = venv.join("bin").join("python");
    if !python.exists() {
        return Err(environment_error(format!(
            "no Python venv at {} (set MANTIS_VENV to use another one)",
            venv.display()
        )));
    }
    // SAFETY: plain CPython start-up calls, made once (guarded by READY) before any other
    // use of the interpreter in this process.
    unsafe {
        if pyo3::ffi::Py_IsInitialized() == 0 {
            init_from_config(&python)?;
            // Py_InitializeFromConfig leaves this thread holding the GIL; hand it back so the
            // simulation threads can attach.
            pyo3::ffi::PyEval_SaveThread();
        }
    }
    Python::attach(|py| -> Result<(), BackendError> {
        // Someone else may have started the interpreter without our venv: add its
        // site-packages explicitly (harmless when already present).
        let code = format!(
            "import os, sys, site, glob\n\
             os.environ.setdefault('MUJOCO_GL', 'egl')\n\
             for p in glob.glob({venv:?} + '/lib/python*/site-packages'):\n    \
                 if p not in sys.path: site.addsitedir(p)\n",
            venv = venv.display().to_string()
        );
        run(py, &code).map_err(|e| environment_error(format!("{e}")))?;
        for module in ["numpy", "mujoco"] {
            py.import(module).map_err(|e| {
                environment_error(format!(
                    "cannot import `{module}` from the venv at {}: {e}",
                    venv.display()
                ))
            })?;
        }
        // MuJoCo prints warnings to stdout, which would scribble over the console UI; keep
        // the latest few per thread instead, for the error that reports a divergence.
        run(py, WARNING_HOOK).map_err(|e| environment_error(format!("{e}")))?;
        Ok(())
    })
}

/// # Safety
/// Must run before the interpreter is initialised, on one thread.
unsafe fn init_from_config(python: &std::path::Path) -> Result<(), BackendError> {
    use pyo3::ffi;
    let exe = CString::new(python.to_string_lossy().as_bytes())
        .map_err(|_| environment_error("venv path contains a NUL byte"))?;
    let mut config = std::mem::MaybeUninit::<ffi::PyConfig>::zeroed();
    unsafe {
        ffi::PyConfig_InitPythonConfig(config.as_mut_ptr());
        let config_ptr = config.as_mut_ptr();
        // The executable decides sys.prefix: next to it Python finds pyvenv.cfg and with it
        // the venv's site-packages.
        let status = ffi::PyConfig_SetBytesString(
            config_ptr,
            &raw mut (*config_ptr).executable,
            exe.as_ptr(),
        );
        if ffi::PyStatus_Exception(status) != 0 {
            ffi::PyConfig_Clear(config_ptr);
            return Err(environment_error(status_message(&status)));
        }
        // Keep the host program's signal handlers (Ctrl-C belongs to the TUI / server).
        (*config_ptr).install_signal_handlers = 0;
        let status = ffi::Py_InitializeFromConfig(config_ptr);
        ffi::PyConfig_Clear(config_ptr);
        if ffi::PyStatus_Exception(status) != 0 {
            return Err(environment_error(format!(
                "cannot start Python from {}: {}",
                python.display(),
                status_message(&status)
            )));
        }
    }
    Ok(())
}

fn status_message(status: &pyo3::ffi::PyStatus) -> String {
    if status.err_msg.is_null() {
        "unknown start-up failure".into()
    } else {
        // SAFETY: CPython sets err_msg to a static NUL-terminated string.
        unsafe { std::ffi::CStr::from_ptr(status.err_msg) }
            .to_string_lossy()
            .into_owned()
    }
}

/// Runs a snippet in a fresh namespace.
pub(crate) fn run(py: Python<'_>, code: &str) -> PyResult<()> {
    let code =
        CString::new(code).map_err(|e| pyo3::exceptions::PyValueError::new_err(e.to_string()))?;
    py.run(&code, None, None)
}

/// A Python exception as a typed error, with its traceback formatted by `traceback`.
pub(crate) fn py_error(py: Python<'_>, err: PyErr) -> BackendError {
    let message = err.to_string();
    let traceback = (|| -> PyResult<String> {
        let tb = py.import("traceback")?;
        let lines = tb.call_method1(
            "format_exception",
            (err.get_type(py), err.value(py), err.traceback(py)),
        )?;
        let parts: Vec<String> = lines.extract()?;
        Ok(parts.concat())
    })()
    .unwrap_or_else(|_| message.clone());
    BackendError::Python { message, traceback }
}

pub(crate) trait PyResultExt<T> {
    fn py_err(self, py: Python<'_>) -> Result<T, BackendError>;
}

impl<T> PyResultExt<T> for PyResult<T> {
    fn py_err(self, py: Python<'_>) -> Result<T, BackendError> {
        self.map_err(|e| py_error(py, e))
    }
}
