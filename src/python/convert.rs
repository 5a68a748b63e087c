//! Conversion at the edge: Python arguments to the core's values (each error naming the
//! argument) and the core's results to numpy arrays.

use crate::error::SphError;
use crate::params::Choice;
use numpy::ndarray::{Array1, Array2};
use numpy::{IntoPyArray, PyArray1, PyArray2, PyReadonlyArray2};
use pyo3::exceptions::{PyTypeError, PyValueError};
use pyo3::prelude::*;

/// Reads `obj` as an (N, 2) array of finite-or-not float64 rows (finiteness is the core's
/// check). Accepts any array-like of real numbers; an empty sequence gives N = 0.
pub fn points_arg(py: Python<'_>, name: &str, obj: &Bound<'_, PyAny>) -> PyResult<Vec<[f64; 2]>> {
    let np = py.import("numpy")?;
    let arr = np
        .call_method1("asarray", (obj,))
        .map_err(|e| PyValueError::new_err(format!("{name}: cannot be read as an array: {e}")))?;
    let dtype = arr.getattr("dtype")?;
    let kind: String = dtype.getattr("kind")?.extract()?;
    if !matches!(kind.as_str(), "f" | "i" | "u") {
        return Err(PyTypeError::new_err(format!(
            "{name}: must be real numbers, got an array of dtype {}",
            dtype.str()?
        )));
    }
    let arr = np.call_method1("ascontiguousarray", (arr, "float64"))?;
    let shape: Vec<usize> = arr.getattr("shape")?.extract()?;
    if shape.iter().product::<usize>() == 0
        && shape.len() <= 2
        && shape.get(1).is_none_or(|&c| c == 2 || shape[0] == 0)
    {
        return Ok(Vec::new());
    }
    if shape.len() != 2 || shape[1] != 2 {
        return Err(PyValueError::new_err(format!(
            "{name}: must have shape (N, 2), got {shape:?}"
        )));
    }
    let view: PyReadonlyArray2<'_, f64> = arr.extract()?;
    let data = view.as_slice()?;
    Ok(data.chunks_exact(2).map(|c| [c[0], c[1]]).collect())
}

/// Reads `obj` as `len` real numbers (any array-like of that size).
pub fn numbers_arg(
    py: Python<'_>,
    name: &str,
    obj: &Bound<'_, PyAny>,
    len: usize,
) -> PyResult<Vec<f64>> {
    let np = py.import("numpy")?;
    let arr = np
        .call_method1("asarray", (obj,))
        .map_err(|e| PyValueError::new_err(format!("{name}: cannot be read as numbers: {e}")))?;
    let kind: String = arr.getattr("dtype")?.getattr("kind")?.extract()?;
    if !matches!(kind.as_str(), "f" | "i" | "u") {
        return Err(PyTypeError::new_err(format!(
            "{name}: must be {len} real numbers"
        )));
    }
    let flat = arr
        .call_method1("astype", ("float64",))?
        .call_method0("ravel")?;
    let v: Vec<f64> = flat.call_method0("tolist")?.extract()?;
    if v.len() != len {
        return Err(PyValueError::new_err(format!(
            "{name}: must be {len} numbers, got {}",
            v.len()
        )));
    }
    Ok(v)
}

/// Reads `obj` as an integer in `min..=max`: ValueError outside (also for huge integers, which
/// pyo3 would report as OverflowError), TypeError for non-integers.
pub fn int_arg(name: &str, obj: &Bound<'_, PyAny>, min: i64, max: i64) -> PyResult<i64> {
    let py = obj.py();
    match obj.extract::<i64>() {
        Ok(v) if (min..=max).contains(&v) => Ok(v),
        Ok(v) => Err(PyValueError::new_err(format!(
            "{name}: must be from {min} to {max}, got {v}"
        ))),
        Err(e) if e.is_instance_of::<pyo3::exceptions::PyOverflowError>(py) => {
            Err(PyValueError::new_err(format!(
                "{name}: must be from {min} to {max}, got {}",
                obj.str()?
            )))
        }
        Err(_) => Err(PyTypeError::new_err(format!(
            "{name}: must be an integer, got {}",
            type_name(obj)
        ))),
    }
}

pub fn type_name(obj: &Bound<'_, PyAny>) -> String {
    obj.get_type()
        .name()
        .map(|n| n.to_string())
        .unwrap_or_else(|_| "?".into())
}

/// A real number (int, float or numpy scalar; not bool); None gives `default`.
pub fn float_arg(name: &str, obj: Option<&Bound<'_, PyAny>>, default: f64) -> PyResult<f64> {
    Ok(opt_float_arg(name, obj)?.unwrap_or(default))
}

/// A real number, or None.
pub fn opt_float_arg(name: &str, obj: Option<&Bound<'_, PyAny>>) -> PyResult<Option<f64>> {
    match obj {
        None => Ok(None),
        Some(o) if o.is_none() => Ok(None),
        Some(o) if o.is_instance_of::<pyo3::types::PyBool>() => Err(PyTypeError::new_err(format!(
            "{name}: must be a real number, got bool"
        ))),
        Some(o) => o.extract::<f64>().map(Some).map_err(|_| {
            PyTypeError::new_err(format!(
                "{name}: must be a real number, got {}",
                type_name(o)
            ))
        }),
    }
}

/// True or False (numpy bools too); None gives `default`.
pub fn bool_arg(name: &str, obj: Option<&Bound<'_, PyAny>>, default: bool) -> PyResult<bool> {
    match obj {
        None => Ok(default),
        Some(o) => o.extract::<bool>().map_err(|_| {
            PyTypeError::new_err(format!(
                "{name}: must be True or False, got {}",
                type_name(o)
            ))
        }),
    }
}

pub fn array2<'py>(py: Python<'py>, rows: Vec<[f64; 2]>) -> Bound<'py, PyArray2<f64>> {
    let n = rows.len();
    Array2::from_shape_vec((n, 2), rows.into_flattened())
        .expect("n x 2 elements")
        .into_pyarray(py)
}

pub fn pairs_array<'py>(py: Python<'py>, pairs: Vec<[u32; 2]>) -> Bound<'py, PyArray2<i64>> {
    let n = pairs.len();
    let flat: Vec<i64> = pairs
        .into_iter()
        .flat_map(|[a, b]| [a as i64, b as i64])
        .collect();
    Array2::from_shape_vec((n, 2), flat)
        .expect("n x 2 elements")
        .into_pyarray(py)
}

pub fn index_range<'py>(py: Python<'py>, r: std::ops::Range<usize>) -> Bound<'py, PyArray1<i64>> {
    Array1::from_iter(r.map(|i| i as i64)).into_pyarray(py)
}

/// An option given by name (None: its default), parsed by the core (`params::Choice`).
pub fn choice_arg<C: Choice + Default>(obj: Option<&Bound<'_, PyAny>>) -> PyResult<C> {
    match obj {
        None => Ok(C::default()),
        Some(o) => {
            let s: String = o.extract().map_err(|_| {
                PyTypeError::new_err(format!(
                    "{}: must be a string, got {}",
                    C::ARG,
                    type_name(o)
                ))
            })?;
            C::parse(&s).map_err(|e: SphError| PyValueError::new_err(e.to_string()))
        }
    }
}

/// Two numbers (any array-like of size 2), or `default` for None.
pub fn pair_arg(
    py: Python<'_>,
    name: &str,
    obj: Option<&Bound<'_, PyAny>>,
    default: [f64; 2],
) -> PyResult<[f64; 2]> {
    match obj {
        None => Ok(default),
        Some(o) => {
            let v = numbers_arg(py, name, o, 2)?;
            Ok([v[0], v[1]])
        }
    }
}
