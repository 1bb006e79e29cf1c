//! The activations fused into the ops that produce a value, and their scalar bodies (written so
//! that they vectorise).

/// An activation fused into the op that produces a value.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Act {
    None,
    Relu,
    Sigmoid,
    /// `x * sigmoid(x)` (SiLU, Swish).
    Silu,
}

/// `e^x` to about 2e-7 relative error for x in [-87, 88] (clamped outside; NaN stays NaN),
/// branch-free so that it vectorises: `x = n ln2 + r`, a degree-6 polynomial for `e^r`, `2^n`
/// built in the exponent bits.
#[inline(always)]
pub(crate) fn exp(x: f32) -> f32 {
    const LN2_HI: f32 = 0.693_359_4;
    const LN2_LO: f32 = -2.121_944_4e-4;
    let x = x.clamp(-87.0, 88.0);
    let n = (x * std::f32::consts::LOG2_E + 0.5).floor();
    let r = x - n * LN2_HI - n * LN2_LO;
    let p = 1.0
        + r * (1.0
            + r * (0.5
                + r * (1.0 / 6.0 + r * (1.0 / 24.0 + r * (1.0 / 120.0 + r * (1.0 / 720.0))))));
    // 2^n without a float-to-int conversion (which does not vectorise): n + 127 + 2^23 holds
    // n + 127 in its low mantissa bits, and the shift moves them into the exponent field.
    let biased = n + (127.0 + 8_388_608.0);
    let scale = f32::from_bits(biased.to_bits() << 23);
    p * scale
}

#[inline(always)]
pub(crate) fn sigmoid(x: f32) -> f32 {
    1.0 / (1.0 + exp(-x))
}

#[inline(always)]
pub(crate) fn act_body(y: &mut [f32], bias: f32, act: Act) {
    match act {
        Act::None => y.iter_mut().for_each(|v| *v += bias),
        Act::Relu => y.iter_mut().for_each(|v| *v = (*v + bias).max(0.0)),
        Act::Sigmoid => y.iter_mut().for_each(|v| *v = sigmoid(*v + bias)),
        Act::Silu => y.iter_mut().for_each(|v| {
            let t = *v + bias;
            *v = t / (1.0 + exp(-t));
        }),
    }
}
