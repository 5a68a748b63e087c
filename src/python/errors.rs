//! Errors at the edge: the exceptions of `sloshy._core` and the mapping of the core's
//! [`SphError`] (and of caught panics) to them.

use crate::error::SphError;
use crate::preflight::Finding;
use pyo3::exceptions::{PyRuntimeError, PyValueError};
use pyo3::prelude::*;
use std::panic::{catch_unwind, AssertUnwindSafe};

pyo3::create_exception!(
    sloshy,
    DivergenceError,
    PyRuntimeError,
    "Raised by SphWorld.step() when a step produces a non-finite position or velocity, or \
     moves a fluid particle out of the domain. The world keeps its state from before that \
     step. Attributes: step (the failed step's number), time (simulated time at its start), \
     particle (insertion index of the first fluid particle at fault), reason."
);

pyo3::create_exception!(
    sloshy,
    PreflightWarning,
    pyo3::exceptions::PyUserWarning,
    "Warned by SphWorld.step() before the first step after a change when the pre-flight \
     checks find a problem: fluid particles closer than half the spacing or coincident, fluid \
     inside walls, or a fixed dt above a stability limit. SphWorld(preflight=\"error\") raises \
     PreflightError instead; preflight=\"off\" skips the checks."
);

pyo3::create_exception!(
    sloshy,
    PreflightError,
    PyValueError,
    "Raised by SphWorld.step() with preflight=\"error\" when the pre-flight checks find a \
     problem (see PreflightWarning); nothing is stepped. Attribute: findings, a list of \
     (code, message) pairs."
);

/// The Python exception for a core error: ValueError naming the argument, or
/// DivergenceError with its attributes.
pub fn to_py_err(py: Python<'_>, e: SphError) -> PyErr {
    match &e {
        SphError::InvalidArgument { .. } => PyValueError::new_err(e.to_string()),
        SphError::Divergence {
            step,
            time,
            particle,
            reason,
        } => {
            let err = DivergenceError::new_err(e.to_string());
            let value = err.value(py);
            let set = || -> PyResult<()> {
                value.setattr("step", *step)?;
                value.setattr("time", *time)?;
                value.setattr("particle", *particle)?;
                value.setattr("reason", *reason)?;
                Ok(())
            };
            match set() {
                Ok(()) => err,
                Err(e) => e,
            }
        }
    }
}

/// The PreflightError for `found` (with its findings as (code, message) pairs).
pub fn preflight_error(py: Python<'_>, found: Vec<Finding>) -> PyErr {
    let text: Vec<String> = found
        .iter()
        .map(|f| format!("{}: {}", f.code, f.message))
        .collect();
    let err = PreflightError::new_err(format!(
        "pre-flight checks failed (nothing was stepped):\n{}",
        text.join("\n")
    ));
    let pairs: Vec<(&str, String)> = found.into_iter().map(|f| (f.code, f.message)).collect();
    match err.value(py).setattr("findings", pairs) {
        Ok(()) => err,
        Err(e) => e,
    }
}

/// Emits each finding as a PreflightWarning.
pub fn preflight_warnings(py: Python<'_>, found: Vec<Finding>) -> PyResult<()> {
    let category = py.get_type::<PreflightWarning>();
    for f in found {
        let msg = std::ffi::CString::new(format!("{}: {}", f.code, f.message))
            .unwrap_or_else(|_| c"pre-flight finding".to_owned());
        PyErr::warn(py, &category, &msg, 1)?;
    }
    Ok(())
}

/// Runs `f`, turning a Rust panic (a bug) into a RuntimeError instead of letting it reach
/// Python as a PanicException.
pub fn guarded<R>(f: impl FnOnce() -> R) -> PyResult<R> {
    catch_unwind(AssertUnwindSafe(f)).map_err(|payload| {
        let what = payload
            .downcast_ref::<&str>()
            .map(|s| s.to_string())
            .or_else(|| payload.downcast_ref::<String>().cloned())
            .unwrap_or_else(|| "unknown panic".into());
        PyRuntimeError::new_err(format!("sloshy internal error (please report): {what}"))
    })
}
