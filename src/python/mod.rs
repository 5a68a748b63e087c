//! The pyo3 bindings, module `sloshy._core`, split by concern: the `SphWorld` class
//! ([`world`]), argument and array conversion ([`convert`]) and exceptions ([`errors`]). They
//! convert and call; they hold no physics and no time-stepping logic.

mod convert;
mod errors;
mod motion;
mod world;

use crate::sampling;
use convert::{array2, int_arg, numbers_arg, points_arg};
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

/// Wall particles along the polyline `points` ((N, 2), N >= 2): `layers` rows at (l + 1/2)
/// spacings to the left of the direction of travel, each segment split into parts of about
/// `spacing`, points within spacing / 2 of an earlier one (at the joints) dropped; an (M, 2)
/// float64 array.
#[pyfunction]
fn sample_polyline<'py>(
    py: Python<'py>,
    points: &Bound<'py, PyAny>,
    spacing: f64,
    layers: &Bound<'py, PyAny>,
) -> PyResult<Bound<'py, PyArray2<f64>>> {
    let pts = points_arg(py, "points", points)?;
    let layers = int_arg("layers", layers, 1, i64::MAX)? as usize;
    let out =
        guarded(|| sampling::polyline(&pts, spacing, layers))?.map_err(|e| to_py_err(py, e))?;
    Ok(array2(py, out))
}

/// The points of the lattice of spacing `spacing` (cell centres from the origin) inside the
/// polygon `points` ((N, 2), N >= 3); with `layers`, only those within `layers` spacings of
/// its edges (a hollow solid); an (M, 2) float64 array.
#[pyfunction]
#[pyo3(signature = (points, spacing, layers=None))]
fn sample_polygon<'py>(
    py: Python<'py>,
    points: &Bound<'py, PyAny>,
    spacing: f64,
    layers: Option<&Bound<'py, PyAny>>,
) -> PyResult<Bound<'py, PyArray2<f64>>> {
    let pts = points_arg(py, "points", points)?;
    let layers = layers
        .map(|l| int_arg("layers", l, 1, i64::MAX).map(|l| l as usize))
        .transpose()?;
    let out =
        guarded(|| sampling::polygon(&pts, spacing, layers))?.map_err(|e| to_py_err(py, e))?;
    Ok(array2(py, out))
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
    m.add_function(wrap_pyfunction!(sample_polyline, m)?)?;
    m.add_function(wrap_pyfunction!(sample_polygon, m)?)?;
    Ok(())
}
