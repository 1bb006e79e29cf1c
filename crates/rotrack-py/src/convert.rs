//! Conversions between Python objects (numpy arrays, TOML values) and the library's types, with
//! the checks that turn bad input into a Python exception.

use std::sync::Arc;

use numpy::{PyArrayDyn, PyArrayMethods, PyReadonlyArrayDyn, PyUntypedArrayMethods};
use pyo3::exceptions::{PyTypeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};
use rotrack::core::{BBox, ColorImage, DepthImage, Detection};

/// A TOML table as a dict of Python values.
pub fn toml_table<'py>(py: Python<'py>, t: &toml::Table) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    for (k, v) in t {
        d.set_item(k, toml_value(py, v)?)?;
    }
    Ok(d)
}

fn toml_value<'py>(py: Python<'py>, v: &toml::Value) -> PyResult<Bound<'py, PyAny>> {
    Ok(match v {
        toml::Value::String(s) => s.into_pyobject(py)?.into_any(),
        toml::Value::Integer(i) => i.into_pyobject(py)?.into_any(),
        toml::Value::Float(f) => f.into_pyobject(py)?.into_any(),
        toml::Value::Boolean(b) => b.into_pyobject(py)?.to_owned().into_any(),
        toml::Value::Datetime(d) => d.to_string().into_pyobject(py)?.into_any(),
        toml::Value::Array(a) => {
            let l = PyList::empty(py);
            for x in a {
                l.append(toml_value(py, x)?)?;
            }
            l.into_any()
        }
        toml::Value::Table(t) => toml_table(py, t)?.into_any(),
    })
}

/// The name of an array's dtype, for messages.
fn dtype_name(a: &Bound<'_, PyAny>) -> String {
    a.getattr("dtype")
        .and_then(|d| d.str())
        .map(|s| s.to_string())
        .unwrap_or_else(|_| "unknown".into())
}

/// Reads the rows of an `(N, 6)` (x1, y1, x2, y2, score, class) or `(N, 5)` (no class: 0) float
/// array of detections, float64 or float32, any strides (no copy of the array is made). An empty
/// array of any shape with 0 elements is no detection.
pub fn detections(obj: &Bound<'_, PyAny>) -> PyResult<Vec<Detection>> {
    if let Ok(a) = obj.cast::<PyArrayDyn<f64>>() {
        let r = a.readonly();
        rows(&r)
    } else if let Ok(a) = obj.cast::<PyArrayDyn<f32>>() {
        let r = a.readonly();
        rows(&r)
    } else if obj.hasattr("dtype")? && obj.hasattr("shape")? {
        Err(PyTypeError::new_err(format!(
            "dets must be a float64 or float32 numpy array, got dtype {}",
            dtype_name(obj)
        )))
    } else {
        Err(PyTypeError::new_err(format!(
            "dets must be a numpy array of shape (N, 6): x1, y1, x2, y2, score, class; got {}",
            obj.get_type().name()?
        )))
    }
}

fn rows<T: numpy::Element + Copy + Into<f64>>(
    a: &PyReadonlyArrayDyn<'_, T>,
) -> PyResult<Vec<Detection>> {
    let shape = a.shape();
    if a.len() == 0 {
        return Ok(Vec::new());
    }
    if shape.len() != 2 || !(shape[1] == 6 || shape[1] == 5) {
        return Err(PyValueError::new_err(format!(
            "dets must have shape (N, 6) (x1, y1, x2, y2, score, class) or (N, 5), got {shape:?}"
        )));
    }
    let view = a.as_array();
    let mut out = Vec::with_capacity(shape[0]);
    for (i, row) in view.outer_iter().enumerate() {
        let v = |j: usize| -> f64 { row[j].into() };
        let (x1, y1, x2, y2, score) = (v(0), v(1), v(2), v(3), v(4));
        if ![x1, y1, x2, y2].iter().all(|c| c.is_finite()) || x2 < x1 || y2 < y1 {
            return Err(PyValueError::new_err(format!(
                "detection {i}: box ({x1}, {y1}, {x2}, {y2}) is not finite or is inverted \
                 (need x1 <= x2, y1 <= y2)"
            )));
        }
        if !score.is_finite() {
            return Err(PyValueError::new_err(format!(
                "detection {i}: score {score} is not finite"
            )));
        }
        let class = if shape[1] == 6 { v(5) } else { 0.0 };
        if !(class.is_finite() && class >= 0.0 && class.fract() == 0.0 && class <= u32::MAX as f64)
        {
            return Err(PyValueError::new_err(format!(
                "detection {i}: class {class} is not a non-negative integer"
            )));
        }
        out.push(Detection {
            bbox: BBox::new(x1, y1, x2, y2),
            score,
            class_id: class as u32,
        });
    }
    Ok(out)
}

/// An `(H, W, 3)` uint8 RGB image (copied into the library's image type).
pub fn color_image(obj: &Bound<'_, PyAny>) -> PyResult<Arc<ColorImage>> {
    let a = obj.cast::<PyArrayDyn<u8>>().map_err(|_| {
        PyTypeError::new_err(format!(
            "image must be a uint8 numpy array of shape (H, W, 3) (RGB), got {}",
            if obj.hasattr("dtype").unwrap_or(false) {
                format!("dtype {}", dtype_name(obj))
            } else {
                obj.get_type()
                    .name()
                    .map(|n| n.to_string())
                    .unwrap_or_default()
            }
        ))
    })?;
    let r = a.readonly();
    let shape = r.shape().to_vec();
    if shape.len() != 3 || shape[2] != 3 || shape[0] == 0 || shape[1] == 0 {
        return Err(PyValueError::new_err(format!(
            "image must have shape (H, W, 3) (RGB), got {shape:?}"
        )));
    }
    let (h, w) = (size(shape[0], "image")?, size(shape[1], "image")?);
    let data = match r.as_slice() {
        Ok(s) => s.to_vec(),
        Err(_) => r.as_array().iter().copied().collect(),
    };
    Ok(Arc::new(ColorImage::new(w, h, data).ok_or_else(|| {
        PyValueError::new_err("image buffer does not match its shape")
    })?))
}

/// An `(H, W)` depth image: uint16 raw units (metres = raw * `scale_m`) or float32/float64 metres
/// (stored in units of `scale_m`, 0 where not finite or not positive).
pub fn depth_image(obj: &Bound<'_, PyAny>, scale_m: f64) -> PyResult<Arc<DepthImage>> {
    let (shape, data) = if let Ok(a) = obj.cast::<PyArrayDyn<u16>>() {
        let r = a.readonly();
        let data = match r.as_slice() {
            Ok(s) => s.to_vec(),
            Err(_) => r.as_array().iter().copied().collect(),
        };
        (r.shape().to_vec(), data)
    } else if let Ok(a) = obj.cast::<PyArrayDyn<f32>>() {
        let r = a.readonly();
        let data = r
            .as_array()
            .iter()
            .map(|&m| metres(m as f64, scale_m))
            .collect();
        (r.shape().to_vec(), data)
    } else if let Ok(a) = obj.cast::<PyArrayDyn<f64>>() {
        let r = a.readonly();
        let data = r.as_array().iter().map(|&m| metres(m, scale_m)).collect();
        (r.shape().to_vec(), data)
    } else {
        return Err(PyTypeError::new_err(
            "depth must be a numpy array of shape (H, W): uint16 raw units or float32/float64 metres",
        ));
    };
    if shape.len() != 2 || shape[0] == 0 || shape[1] == 0 {
        return Err(PyValueError::new_err(format!(
            "depth must have shape (H, W), got {shape:?}"
        )));
    }
    let (h, w) = (size(shape[0], "depth")?, size(shape[1], "depth")?);
    Ok(Arc::new(DepthImage {
        width: w,
        height: h,
        data,
        scale_m,
    }))
}

fn metres(m: f64, scale_m: f64) -> u16 {
    if m.is_finite() && m > 0.0 {
        (m / scale_m).round().min(u16::MAX as f64) as u16
    } else {
        0
    }
}

fn size(n: usize, what: &str) -> PyResult<u32> {
    u32::try_from(n)
        .map_err(|_| PyValueError::new_err(format!("{what} dimension {n} is too large")))
}
