//! Wall motion laws to and from Python dicts (the form scene files write them in):
//!
//! - `{"sine": {"amplitude": (ax, ay), "period": T, "phase": phi}}` (phase optional, 0);
//! - `{"table": [[t, vx, vy], ...]}`;
//! - `{"rotate": {"centre": (x, y), "omega": w}}`, or with `"sine": {"amplitude": radians,
//!   "period": T, "phase": phi}` or `"table": [[t, omega], ...]` instead of `"omega"`.

use super::convert::{float_arg, numbers_arg, type_name};
use crate::motion::{Motion, Rate};
use pyo3::exceptions::{PyTypeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::PyDict;

const FORMS: &str = "one of sine = {amplitude, period, phase}, table = [[t, vx, vy], ...] or \
                     rotate = {centre, and omega, sine = {amplitude, period, phase} or table = \
                     [[t, omega], ...]}";

/// The law a dict describes; errors start with "motion: ".
pub fn motion_arg(py: Python<'_>, obj: &Bound<'_, PyAny>) -> PyResult<Motion> {
    let (form, body) = single_entry(obj, "motion", &["sine", "table", "rotate"])?;
    let motion = match form.as_str() {
        "sine" => {
            let d = table_of(&body, "motion.sine", &["amplitude", "period", "phase"])?;
            let a = numbers_arg(
                py,
                "motion.sine.amplitude",
                &required(&d, "amplitude", "sine")?,
                2,
            )?;
            Motion::Sine {
                amplitude: [a[0], a[1]],
                period: number(&d, "period", "sine")?,
                phase: float_arg("motion.sine.phase", d.get_item("phase")?.as_ref(), 0.0)?,
            }
        }
        "table" => Motion::Table {
            rows: rows_arg(py, "motion.table", &body, 3)?
                .into_iter()
                .map(|r| [r[0], r[1], r[2]])
                .collect(),
        },
        _ => {
            let d = table_of(
                &body,
                "motion.rotate",
                &["centre", "omega", "sine", "table"],
            )?;
            let c = numbers_arg(
                py,
                "motion.rotate.centre",
                &required(&d, "centre", "rotate")?,
                2,
            )?;
            let laws: Vec<&str> = ["omega", "sine", "table"]
                .into_iter()
                .filter(|k| d.contains(k).unwrap_or(false))
                .collect();
            if laws.len() != 1 {
                return Err(PyValueError::new_err(format!(
                    "motion.rotate: give one of omega, sine or table, got {}",
                    if laws.is_empty() {
                        "none".to_string()
                    } else {
                        laws.join(", ")
                    }
                )));
            }
            let turn = match laws[0] {
                "omega" => Rate::Steady(number(&d, "omega", "rotate")?),
                "sine" => {
                    let s = table_of(
                        &required(&d, "sine", "rotate")?,
                        "motion.rotate.sine",
                        &["amplitude", "period", "phase"],
                    )?;
                    Rate::Sine {
                        amplitude: number(&s, "amplitude", "rotate.sine")?,
                        period: number(&s, "period", "rotate.sine")?,
                        phase: float_arg(
                            "motion.rotate.sine.phase",
                            s.get_item("phase")?.as_ref(),
                            0.0,
                        )?,
                    }
                }
                _ => {
                    let rows = rows_arg(
                        py,
                        "motion.rotate.table",
                        &required(&d, "table", "rotate")?,
                        2,
                    )?;
                    Rate::Table {
                        times: rows.iter().map(|r| r[0]).collect(),
                        rates: rows.iter().map(|r| r[1]).collect(),
                    }
                }
            };
            Motion::Rotate {
                centre: [c[0], c[1]],
                turn,
            }
        }
    };
    Ok(motion)
}

/// The dict of a law (the form [`motion_arg`] reads).
pub fn motion_dict<'py>(py: Python<'py>, m: &Motion) -> PyResult<Bound<'py, PyDict>> {
    let out = PyDict::new(py);
    match m {
        Motion::Sine {
            amplitude,
            period,
            phase,
        } => {
            let d = PyDict::new(py);
            d.set_item("amplitude", (amplitude[0], amplitude[1]))?;
            d.set_item("period", period)?;
            d.set_item("phase", phase)?;
            out.set_item("sine", d)?;
        }
        Motion::Table { rows } => {
            let rows: Vec<Vec<f64>> = rows.iter().map(|r| r.to_vec()).collect();
            out.set_item("table", rows)?;
        }
        Motion::Rotate { centre, turn } => {
            let d = PyDict::new(py);
            d.set_item("centre", (centre[0], centre[1]))?;
            match turn {
                Rate::Steady(w) => d.set_item("omega", w)?,
                Rate::Sine {
                    amplitude,
                    period,
                    phase,
                } => {
                    let s = PyDict::new(py);
                    s.set_item("amplitude", amplitude)?;
                    s.set_item("period", period)?;
                    s.set_item("phase", phase)?;
                    d.set_item("sine", s)?;
                }
                Rate::Table { times, rates } => {
                    let rows: Vec<[f64; 2]> =
                        times.iter().zip(rates).map(|(&t, &w)| [t, w]).collect();
                    d.set_item("table", rows)?;
                }
            }
            out.set_item("rotate", d)?;
        }
    }
    Ok(out)
}

/// The one (key, value) of a dict whose key is one of `keys`.
fn single_entry<'py>(
    obj: &Bound<'py, PyAny>,
    name: &str,
    keys: &[&str],
) -> PyResult<(String, Bound<'py, PyAny>)> {
    let d = obj.cast::<PyDict>().map_err(|_| {
        PyTypeError::new_err(format!(
            "{name}: must be a dict, {FORMS}; got {}",
            type_name(obj)
        ))
    })?;
    if d.len() != 1 {
        return Err(PyValueError::new_err(format!(
            "{name}: must have exactly one entry, {FORMS}; got {}",
            d.len()
        )));
    }
    let (k, v) = d.iter().next().expect("one entry");
    let k: String = k
        .extract()
        .map_err(|_| PyTypeError::new_err(format!("{name}: its key must be a string")))?;
    if !keys.contains(&k.as_str()) {
        return Err(PyValueError::new_err(format!(
            "{name}: unknown form {k:?}; {FORMS}"
        )));
    }
    Ok((k, v))
}

/// `obj` as a dict whose keys are all in `known`.
fn table_of<'py>(
    obj: &Bound<'py, PyAny>,
    name: &str,
    known: &[&str],
) -> PyResult<Bound<'py, PyDict>> {
    let d = obj
        .cast::<PyDict>()
        .map_err(|_| {
            PyTypeError::new_err(format!("{name}: must be a dict, got {}", type_name(obj)))
        })?
        .clone();
    for k in d.keys() {
        let k: String = k.extract().unwrap_or_default();
        if !known.contains(&k.as_str()) {
            return Err(PyValueError::new_err(format!(
                "{name}.{k}: unknown key; known: {}",
                known.join(", ")
            )));
        }
    }
    Ok(d)
}

fn required<'py>(d: &Bound<'py, PyDict>, key: &str, form: &str) -> PyResult<Bound<'py, PyAny>> {
    d.get_item(key)?
        .filter(|v| !v.is_none())
        .ok_or_else(|| PyValueError::new_err(format!("motion.{form}: missing {key}")))
}

/// A required real number `key` of `d` (None is not one).
fn number(d: &Bound<'_, PyDict>, key: &str, form: &str) -> PyResult<f64> {
    float_arg(
        &format!("motion.{form}.{key}"),
        Some(&required(d, key, form)?),
        f64::NAN,
    )
}

/// Rows of `width` numbers (an (N, width) array-like).
fn rows_arg(
    py: Python<'_>,
    name: &str,
    obj: &Bound<'_, PyAny>,
    width: usize,
) -> PyResult<Vec<Vec<f64>>> {
    let np = py.import("numpy")?;
    let arr = np.call_method1("asarray", (obj,)).map_err(|e| {
        PyValueError::new_err(format!("{name}: cannot be read as rows of numbers: {e}"))
    })?;
    let kind: String = arr.getattr("dtype")?.getattr("kind")?.extract()?;
    let shape: Vec<usize> = arr.getattr("shape")?.extract()?;
    if !matches!(kind.as_str(), "f" | "i" | "u") || shape.len() != 2 || shape[1] != width {
        return Err(PyValueError::new_err(format!(
            "{name}: must be rows of {width} numbers, got shape {shape:?}"
        )));
    }
    arr.call_method1("astype", ("float64",))?
        .call_method0("tolist")?
        .extract()
}
