//! Shape arithmetic of plan building: window geometry (pads, strides, auto_pad, ceil_mode),
//! broadcasting and axis normalisation, each checked against the node it comes from.

use crate::error::EngineError;
use crate::kernels::Window;
use crate::onnx::Node;

/// Output size of a window along one axis, per ONNX's pads or auto_pad rules, and the leading pad.
#[allow(clippy::too_many_arguments)]
fn window_axis(
    node: &Node,
    input: usize,
    k: usize,
    s: usize,
    d: usize,
    pads: (usize, usize),
    auto_pad: &str,
    ceil: bool,
) -> Result<(usize, usize), EngineError> {
    let reach = d * (k - 1) + 1;
    let (out, lead) = match auto_pad {
        "NOTSET" | "" => {
            let span = input + pads.0 + pads.1;
            if span < reach {
                return Err(node.bad(format!(
                    "the window ({reach} wide) is larger than the padded input ({span})"
                )));
            }
            let mut out = if ceil {
                (span - reach).div_ceil(s) + 1
            } else {
                (span - reach) / s + 1
            };
            // ONNX/PyTorch rule: the last window must start inside the input or the leading pad.
            if ceil && (out - 1) * s >= input + pads.0 {
                out -= 1;
            }
            (out, pads.0)
        }
        "VALID" => {
            if input < reach {
                return Err(node.bad("the window is larger than the input"));
            }
            ((input - reach) / s + 1, 0)
        }
        "SAME_UPPER" | "SAME_LOWER" => {
            let out = input.div_ceil(s);
            let total = ((out - 1) * s + reach).saturating_sub(input);
            let lead = if auto_pad == "SAME_UPPER" {
                total / 2
            } else {
                total - total / 2
            };
            (out, lead)
        }
        other => return Err(node.bad(format!("auto_pad `{other}` is not an ONNX value"))),
    };
    Ok((out, lead))
}

/// The 2-D window of a Conv or MaxPool node over an NCHW input of shape `x`.
pub(super) fn window(
    node: &Node,
    x: &[usize],
    kernel: (usize, usize),
) -> Result<Window, EngineError> {
    if x.len() != 4 {
        return Err(node.bad(format!(
            "input of shape {x:?}: this engine runs 2-D windows over NCHW tensors only"
        )));
    }
    let two = |name: &str, default: usize| -> Result<(usize, usize), EngineError> {
        match node.ints(name)? {
            None => Ok((default, default)),
            Some(v) if v.len() == 2 && v.iter().all(|&e| e >= 1) => {
                Ok((v[0] as usize, v[1] as usize))
            }
            Some(v) => Err(node.bad(format!("`{name}` {v:?} is not two positive values"))),
        }
    };
    let (sh, sw) = two("strides", 1)?;
    let (dh, dw) = two("dilations", 1)?;
    let pads = match node.ints("pads")? {
        None => [0; 4],
        Some(p) if p.len() == 4 && p.iter().all(|&e| e >= 0) => {
            [p[0] as usize, p[1] as usize, p[2] as usize, p[3] as usize]
        }
        Some(p) => return Err(node.bad(format!("`pads` {p:?} is not four non-negative values"))),
    };
    let auto_pad = node.string("auto_pad", "NOTSET")?;
    let ceil = node.int("ceil_mode", 0)? != 0;
    let (kh, kw) = kernel;
    if kh == 0 || kw == 0 {
        return Err(node.bad("empty kernel"));
    }
    let (oh, pt) = window_axis(node, x[2], kh, sh, dh, (pads[0], pads[2]), &auto_pad, ceil)?;
    let (ow, pl) = window_axis(node, x[3], kw, sw, dw, (pads[1], pads[3]), &auto_pad, ceil)?;
    Ok(Window {
        kh,
        kw,
        sh,
        sw,
        dh,
        dw,
        pt,
        pl,
        ih: x[2],
        iw: x[3],
        oh,
        ow,
    })
}

pub(super) fn broadcast(node: &Node, a: &[usize], b: &[usize]) -> Result<Vec<usize>, EngineError> {
    let rank = a.len().max(b.len());
    let mut out = vec![0; rank];
    for i in 0..rank {
        let da = if i + a.len() >= rank {
            a[i + a.len() - rank]
        } else {
            1
        };
        let db = if i + b.len() >= rank {
            b[i + b.len() - rank]
        } else {
            1
        };
        out[i] = match (da, db) {
            (x, y) if x == y => x,
            (1, y) => y,
            (x, 1) => x,
            _ => return Err(node.bad(format!("shapes {a:?} and {b:?} do not broadcast"))),
        };
    }
    Ok(out)
}

pub(super) fn axis(node: &Node, a: i64, rank: usize) -> Result<usize, EngineError> {
    let r = rank as i64;
    if a < -r || a >= r {
        return Err(node.bad(format!("axis {a} is out of range for rank {rank}")));
    }
    Ok(if a < 0 { (a + r) as usize } else { a as usize })
}
