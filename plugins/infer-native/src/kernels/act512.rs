//! The activations on 16-lane AVX-512 vectors, for kernels that apply them in registers.

use std::arch::x86_64::*;

use crate::kernels::act::Act;

/// `e^x`, as [`super::exp`] (same reduction and polynomial).
#[inline(always)]
unsafe fn exp(x: __m512) -> __m512 {
    // SAFETY: AVX-512F, as the caller guarantees.
    unsafe {
        let x = _mm512_min_ps(
            _mm512_max_ps(x, _mm512_set1_ps(-87.0)),
            _mm512_set1_ps(88.0),
        );
        let n =
            _mm512_roundscale_ps::<{ _MM_FROUND_TO_NEG_INF | _MM_FROUND_NO_EXC }>(_mm512_fmadd_ps(
                x,
                _mm512_set1_ps(std::f32::consts::LOG2_E),
                _mm512_set1_ps(0.5),
            ));
        let r = _mm512_fnmadd_ps(n, _mm512_set1_ps(0.693_359_4), x);
        let r = _mm512_fnmadd_ps(n, _mm512_set1_ps(-2.121_944_4e-4), r);
        let mut p = _mm512_set1_ps(1.0 / 720.0);
        for c in [1.0 / 120.0, 1.0 / 24.0, 1.0 / 6.0, 0.5, 1.0, 1.0] {
            p = _mm512_fmadd_ps(p, r, _mm512_set1_ps(c));
        }
        // p * 2^n in one instruction.
        _mm512_scalef_ps(p, n)
    }
}

/// `1 / d` from the 14-bit estimate and one Newton step (about 1e-7 relative).
#[inline(always)]
unsafe fn recip(d: __m512) -> __m512 {
    // SAFETY: AVX-512F, as the caller guarantees.
    unsafe {
        let e = _mm512_rcp14_ps(d);
        _mm512_mul_ps(e, _mm512_fnmadd_ps(d, e, _mm512_set1_ps(2.0)))
    }
}

/// `act(v + bias)` for activation `A`: 0 none, 1 ReLU, 2 sigmoid, 3 SiLU (kernels compiled once
/// per activation take it as a const parameter).
///
/// # Safety
/// AVX-512F must be available.
#[inline(always)]
pub(crate) unsafe fn apply_c<const A: u8>(v: __m512, bias: __m512) -> __m512 {
    // SAFETY: forwarded.
    unsafe {
        match A {
            0 => apply(v, bias, Act::None),
            1 => apply(v, bias, Act::Relu),
            2 => apply(v, bias, Act::Sigmoid),
            _ => apply(v, bias, Act::Silu),
        }
    }
}

/// `act(v + bias)`.
///
/// # Safety
/// AVX-512F must be available (callers are `#[target_feature(enable = "avx512f")]`).
#[inline(always)]
pub(crate) unsafe fn apply(v: __m512, bias: __m512, act: Act) -> __m512 {
    // SAFETY: AVX-512F, as the caller guarantees.
    unsafe {
        let t = _mm512_add_ps(v, bias);
        match act {
            Act::None => t,
            Act::Relu => _mm512_max_ps(t, _mm512_setzero_ps()),
            Act::Sigmoid => recip(_mm512_add_ps(
                _mm512_set1_ps(1.0),
                exp(_mm512_sub_ps(_mm512_setzero_ps(), t)),
            )),
            Act::Silu => _mm512_mul_ps(
                t,
                recip(_mm512_add_ps(
                    _mm512_set1_ps(1.0),
                    exp(_mm512_sub_ps(_mm512_setzero_ps(), t)),
                )),
            ),
        }
    }
}
