//! A plain row-major f32 tensor and the description of a model's inputs and outputs.

use std::fmt;

use crate::error::{InferError, Result};

/// A dense row-major f32 tensor: `data.len()` is the product of `shape`.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Tensor {
    /// Dimensions, outermost first.
    pub shape: Vec<usize>,
    /// Values in row-major order.
    pub data: Vec<f32>,
}

impl Tensor {
    /// Wraps `data`, checking that its length matches `shape`.
    pub fn new(shape: Vec<usize>, data: Vec<f32>) -> Result<Self> {
        let expected: usize = shape.iter().product();
        if expected != data.len() {
            return Err(InferError::TensorSize {
                shape,
                expected,
                actual: data.len(),
            });
        }
        Ok(Tensor { shape, data })
    }

    /// A tensor of zeros.
    pub fn zeros(shape: Vec<usize>) -> Self {
        let n = shape.iter().product();
        Tensor {
            shape,
            data: vec![0.0; n],
        }
    }

    /// A tensor filled with `value`.
    pub fn full(shape: Vec<usize>, value: f32) -> Self {
        let n = shape.iter().product();
        Tensor {
            shape,
            data: vec![value; n],
        }
    }

    /// Number of values.
    pub fn len(&self) -> usize {
        self.data.len()
    }

    /// Whether the tensor holds no values.
    pub fn is_empty(&self) -> bool {
        self.data.is_empty()
    }

    /// The largest absolute difference to `other`, `None` when the shapes differ.
    pub fn max_abs_diff(&self, other: &Tensor) -> Option<f32> {
        (self.shape == other.shape).then(|| {
            self.data
                .iter()
                .zip(&other.data)
                .map(|(a, b)| (a - b).abs())
                .fold(0.0, f32::max)
        })
    }
}

/// One input or output of a model: its name and shape (`None` for a dimension the model leaves open).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct TensorInfo {
    /// The name in the model graph.
    pub name: String,
    /// The dimensions; `None` where the model accepts any size.
    pub shape: Vec<Option<usize>>,
}

impl TensorInfo {
    /// The shape when every dimension is fixed.
    pub fn fixed_shape(&self) -> Option<Vec<usize>> {
        self.shape.iter().copied().collect()
    }

    /// Whether a tensor of `shape` fits (same rank, equal fixed dimensions).
    pub fn accepts(&self, shape: &[usize]) -> bool {
        self.shape.len() == shape.len()
            && self
                .shape
                .iter()
                .zip(shape)
                .all(|(d, s)| d.is_none_or(|d| d == *s))
    }
}

impl fmt::Display for TensorInfo {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{} [", self.name)?;
        for (i, d) in self.shape.iter().enumerate() {
            if i > 0 {
                write!(f, ",")?;
            }
            match d {
                Some(d) => write!(f, "{d}")?,
                None => write!(f, "?")?,
            }
        }
        write!(f, "]")
    }
}

/// Checks named inputs against a model's signature: every model input given exactly once, no
/// unknown names, ranks and fixed dimensions equal. Backends call this before running so that
/// both report the same clear error.
pub fn check_inputs(signature: &[TensorInfo], inputs: &[(&str, &Tensor)]) -> Result<()> {
    for (name, t) in inputs {
        let Some(info) = signature.iter().find(|i| i.name == *name) else {
            return Err(InferError::BadInput {
                input: name.to_string(),
                message: format!(
                    "the model has no such input; its inputs are: {}",
                    signature
                        .iter()
                        .map(|i| i.to_string())
                        .collect::<Vec<_>>()
                        .join(", ")
                ),
            });
        };
        let expected: usize = t.shape.iter().product();
        if expected != t.data.len() {
            return Err(InferError::TensorSize {
                shape: t.shape.clone(),
                expected,
                actual: t.data.len(),
            });
        }
        if !info.accepts(&t.shape) {
            return Err(InferError::BadInput {
                input: name.to_string(),
                message: format!("shape {:?} does not fit the model's {info}", t.shape),
            });
        }
        if inputs.iter().filter(|(n, _)| n == name).count() > 1 {
            return Err(InferError::BadInput {
                input: name.to_string(),
                message: "given more than once".into(),
            });
        }
    }
    for info in signature {
        if !inputs.iter().any(|(n, _)| *n == info.name) {
            return Err(InferError::BadInput {
                input: info.name.clone(),
                message: format!("missing; expected {info}"),
            });
        }
    }
    Ok(())
}

/// [`check_inputs`], then the tensors in the signature's order (each present exactly once once
/// checked): what a backend that feeds inputs by position needs.
pub fn ordered_inputs<'a>(
    signature: &[TensorInfo],
    inputs: &[(&str, &'a Tensor)],
) -> Result<Vec<&'a Tensor>> {
    check_inputs(signature, inputs)?;
    Ok(signature
        .iter()
        .filter_map(|info| {
            inputs
                .iter()
                .find(|(n, _)| *n == info.name)
                .map(|(_, t)| *t)
        })
        .collect())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sig() -> Vec<TensorInfo> {
        vec![TensorInfo {
            name: "images".into(),
            shape: vec![Some(1), Some(3), None, None],
        }]
    }

    #[test]
    fn tensor_checks_its_length() {
        assert!(Tensor::new(vec![2, 3], vec![0.0; 6]).is_ok());
        let e = Tensor::new(vec![2, 3], vec![0.0; 5]).unwrap_err();
        assert!(e.to_string().contains("needs 6 values, got 5"), "{e}");
        assert_eq!(Tensor::zeros(vec![0, 4]).len(), 0);
    }

    #[test]
    fn max_abs_diff_needs_equal_shapes() {
        let a = Tensor::new(vec![2], vec![1.0, 2.0]).unwrap();
        let b = Tensor::new(vec![2], vec![1.5, 1.0]).unwrap();
        assert_eq!(a.max_abs_diff(&b), Some(1.0));
        assert_eq!(a.max_abs_diff(&Tensor::zeros(vec![1, 2])), None);
    }

    #[test]
    fn check_inputs_reports_each_problem() {
        let ok = Tensor::zeros(vec![1, 3, 8, 8]);
        assert!(check_inputs(&sig(), &[("images", &ok)]).is_ok());
        let bad = Tensor::zeros(vec![1, 1, 8, 8]);
        let e = check_inputs(&sig(), &[("images", &bad)])
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("images [1,3,?,?]") && e.contains("[1, 1, 8, 8]"),
            "{e}"
        );
        let e = check_inputs(&sig(), &[("image", &ok)])
            .unwrap_err()
            .to_string();
        assert!(e.contains("no such input") && e.contains("images"), "{e}");
        let e = check_inputs(&sig(), &[]).unwrap_err().to_string();
        assert!(e.contains("missing"), "{e}");
        let short = Tensor {
            shape: vec![1, 3, 8, 8],
            data: vec![0.0; 3],
        };
        assert!(matches!(
            check_inputs(&sig(), &[("images", &short)]),
            Err(InferError::TensorSize { .. })
        ));
    }
}
