//! numpy arrays in and out: shapes checked against what the call expects, NaN refused, every
//! error a `ValueError` naming the argument.

use numpy::{AllowTypeChange, PyArray1, PyArray2, PyArrayLikeDyn, PyArrayMethods, PyUntypedArrayMethods};
use pyo3::prelude::*;

use crate::errors::value_error;

/// The expected shape of a 2-D argument: `rows` (None: any number ≥ 1) × `cols`.
pub struct Shape<'a> {
    /// The argument's name in messages.
    pub name: &'a str,
    /// Required number of rows, if fixed.
    pub rows: Option<usize>,
    /// Required number of columns.
    pub cols: usize,
    /// What a row is, for messages (e.g. "act_dim").
    pub cols_name: &'a str,
}

/// Reads `value` (anything `numpy.asarray` takes) as a float64 matrix of `shape`, row-major;
/// returns (rows, data). Refuses NaN and ±∞.
pub fn matrix(value: &Bound<'_, PyAny>, shape: &Shape) -> PyResult<(usize, Vec<f64>)> {
    let array: PyArrayLikeDyn<'_, f64, AllowTypeChange> = value.extract().map_err(|e| {
        value_error(format!("{}: expected an array of float64 numbers, got {}: {e}", shape.name, type_name(value)))
    })?;
    let dims = array.shape().to_vec();
    let expected = match shape.rows {
        Some(r) => format!("[{r}, {}] ({} × {})", shape.cols, "num_envs", shape.cols_name),
        None => format!("[n, {}] (n × {})", shape.cols, shape.cols_name),
    };
    let ok = dims.len() == 2 && dims[1] == shape.cols && shape.rows.is_none_or(|r| dims[0] == r) && dims[0] > 0;
    if !ok {
        return Err(value_error(format!("{}: expected shape {expected}, got {dims:?}", shape.name)));
    }
    let data: Vec<f64> = array.as_array().iter().copied().collect();
    if let Some(k) = data.iter().position(|v| !v.is_finite()) {
        return Err(value_error(format!(
            "{}[{}, {}] = {} is not finite",
            shape.name,
            k / shape.cols,
            k % shape.cols,
            data[k]
        )));
    }
    Ok((dims[0], data))
}

/// Reads `value` as a float64 vector of length `len` (finite entries).
pub fn vector(value: &Bound<'_, PyAny>, name: &str, len: usize) -> PyResult<Vec<f64>> {
    let array: PyArrayLikeDyn<'_, f64, AllowTypeChange> = value
        .extract()
        .map_err(|e| value_error(format!("{name}: expected an array of float64 numbers, got {}: {e}", type_name(value))))?;
    let dims = array.shape().to_vec();
    if dims != [len] {
        return Err(value_error(format!("{name}: expected shape [{len}], got {dims:?}")));
    }
    let data: Vec<f64> = array.as_array().iter().copied().collect();
    if let Some(k) = data.iter().position(|v| !v.is_finite()) {
        return Err(value_error(format!("{name}[{k}] = {} is not finite", data[k])));
    }
    Ok(data)
}

fn type_name(value: &Bound<'_, PyAny>) -> String {
    value.get_type().name().map(|n| n.to_string()).unwrap_or_else(|_| "?".into())
}

/// A `rows × cols` float64 array from row-major `data`.
pub fn to_matrix<'py, T: numpy::Element>(py: Python<'py>, data: Vec<T>, rows: usize, cols: usize) -> PyResult<Bound<'py, PyArray2<T>>> {
    PyArray1::from_vec(py, data).reshape([rows, cols])
}

/// A 1-D array from `data`.
pub fn to_vector<T: numpy::Element>(py: Python<'_>, data: Vec<T>) -> Bound<'_, PyArray1<T>> {
    PyArray1::from_vec(py, data)
}
