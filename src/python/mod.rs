//! The pyo3 bindings, module `sloshy._core`, split by concern: the `SphWorld` class
//! ([`world`]), argument and array conversion ([`convert`]) and exceptions ([`errors`]). They
//! convert and call; they hold no physics and no time-stepping logic.

mod convert;
mod errors;
mod world;

use crate::sampling;
use convert::{array2, int_arg, numbers_arg};
use errors::{guarded, to_py_err, DivergenceError, PreflightError, PreflightWarning};
use numpy::PyArray2;
use pyo3::prelude::*;

/// The square lattice of spacing `spacing` filling the box of lower corner `lower` and
/// size `size` (each side a whole multiple of the spacing), one particle per cell centre,
/// as an (N, 2) float64 array.
#[pyfunction]
fn sample_lattice<'py>(
    py: Python<'py>,
    lower: &Bound<'py, PyAny>,
    size: &Bound<'py, PyAny>,
    spacing: f64,
) -> PyResult<Bound<'py, PyArray2<f64>>> {
    let lo = numbers_arg(py, "lower", lower, 2)?;
    let sz = numbers_arg(py, "size", size, 2)?;
    let pts = guarded(|| sampling::lattice([lo[0], lo[1]], [sz[0], sz[1]], spacing))?
        .map_err(|e| to_py_err(py, e))?;
    Ok(array2(py, pts))
}

/// `layers` layers of wall particles of spacing `spacing` lining the inside of the box of
/// lower corner `lower` and size `size` (the seed's tank walls), as an (M, 2) float64 array.
#[pyfunction]
fn sample_box_walls<'py>(
    py: Python<'py>,
    lower: &Bound<'py, PyAny>,
    size: &Bound<'py, PyAny>,
    spacing: f64,
    layers: &Bound<'py, PyAny>,
) -> PyResult<Bound<'py, PyArray2<f64>>> {
    let lo = numbers_arg(py, "lower", lower, 2)?;
    let sz = numbers_arg(py, "size", size, 2)?;
    let layers = int_arg("layers", layers, 1, i64::MAX)? as usize;
    let pts = guarded(|| sampling::box_walls([lo[0], lo[1]], [sz[0], sz[1]], spacing, layers))?
        .map_err(|e| to_py_err(py, e))?;
    Ok(array2(py, pts))
}

#[pymodule]
fn _core(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    m.add_class::<world::SphWorld>()?;
    m.add("DivergenceError", m.py().get_type::<DivergenceError>())?;
    m.add("PreflightWarning", m.py().get_type::<PreflightWarning>())?;
    m.add("PreflightError", m.py().get_type::<PreflightError>())?;
    m.add_function(wrap_pyfunction!(sample_lattice, m)?)?;
    m.add_function(wrap_pyfunction!(sample_box_walls, m)?)?;
    Ok(())
}
