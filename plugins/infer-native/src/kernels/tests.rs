//! Kernels against naive versions, on every instruction set the CPU has and the portable one.

use super::*;

#[test]
fn exp_is_accurate_over_the_range_used() {
    let mut worst = 0.0f64;
    let mut x = -80.0f32;
    while x < 80.0 {
        let rel = ((exp(x) as f64 - (x as f64).exp()) / (x as f64).exp()).abs();
        worst = worst.max(rel);
        x += 0.037;
    }
    assert!(worst < 5e-7, "worst relative error {worst}");
    assert!(exp(-1000.0) >= 0.0 && exp(-1000.0) < 1e-37);
    assert!(exp(1000.0).is_finite());
}

#[test]
fn silu_and_sigmoid_match_the_definition() {
    let x: Vec<f32> = (-200..200).map(|i| i as f32 * 0.1).collect();
    let mut y = vec![0.0; x.len()];
    unary(Isa::detect(), &x, &mut y, Act::Silu, false);
    for (a, b) in x.iter().zip(&y) {
        let want = *a as f64 / (1.0 + (-*a as f64).exp());
        assert!(
            (*b as f64 - want).abs() < 1e-5,
            "silu({a}) = {b}, want {want}"
        );
    }
    unary(Isa::detect(), &x, &mut y, Act::Sigmoid, false);
    for (a, b) in x.iter().zip(&y) {
        let want = 1.0 / (1.0 + (-*a as f64).exp());
        assert!((*b as f64 - want).abs() < 1e-6);
    }
}

fn naive_conv_plane(inp: &[f32], w: &[f32], g: &Window) -> Vec<f32> {
    let mut out = vec![0.0; g.oh * g.ow];
    for oy in 0..g.oh {
        for ox in 0..g.ow {
            let mut acc = 0.0;
            for ky in 0..g.kh {
                for kx in 0..g.kw {
                    let iy = (oy * g.sh + ky * g.dh) as isize - g.pt as isize;
                    let ix = (ox * g.sw + kx * g.dw) as isize - g.pl as isize;
                    if iy >= 0 && ix >= 0 && (iy as usize) < g.ih && (ix as usize) < g.iw {
                        acc += w[ky * g.kw + kx] * inp[iy as usize * g.iw + ix as usize];
                    }
                }
            }
            out[oy * g.ow + ox] = acc;
        }
    }
    out
}

fn window(k: usize, s: usize, d: usize, p: usize, ih: usize, iw: usize) -> Window {
    let o = |i: usize| (i + 2 * p - d * (k - 1) - 1) / s + 1;
    Window {
        kh: k,
        kw: k,
        sh: s,
        sw: s,
        dh: d,
        dw: d,
        pt: p,
        pl: p,
        ih,
        iw,
        oh: o(ih),
        ow: o(iw),
    }
}

#[test]
fn depthwise_and_im2col_match_a_naive_convolution() {
    for &(k, s, d, p, ih, iw) in &[
        (3, 1, 1, 1, 7, 9),
        (3, 2, 1, 1, 8, 11),
        (5, 2, 1, 2, 9, 9),
        (3, 3, 2, 2, 10, 13),
        (1, 1, 1, 0, 4, 5),
        (2, 2, 1, 0, 6, 6),
    ] {
        let g = window(k, s, d, p, ih, iw);
        let inp: Vec<f32> = (0..ih * iw).map(|i| ((i * 37) % 17) as f32 - 8.0).collect();
        let w: Vec<f32> = (0..k * k).map(|i| (i as f32 * 0.3) - 1.0).collect();
        let want = naive_conv_plane(&inp, &w, &g);
        for isa in [Isa::detect(), Isa::PORTABLE] {
            let mut out = vec![0.0; g.oh * g.ow];
            let mut phase = Vec::new();
            let dw = Depthwise::new(&g, isa);
            dw.plane(&inp, &w, 0.0, Act::None, &mut out, &mut phase, 0..g.oh);
            // Again in two row ranges, as a team splits it.
            let mut halves = vec![f32::NAN; g.oh * g.ow];
            dw.plane(
                &inp,
                &w,
                0.0,
                Act::None,
                &mut halves,
                &mut phase,
                0..g.oh / 2,
            );
            dw.plane(
                &inp,
                &w,
                0.0,
                Act::None,
                &mut halves,
                &mut phase,
                g.oh / 2..g.oh,
            );
            assert_eq!(
                out,
                halves,
                "depthwise {k}/{s}/{d}/{p} in halves ({})",
                isa.name()
            );
            for (a, b) in out.iter().zip(&want) {
                assert!(
                    (a - b).abs() < 1e-4,
                    "depthwise {k}/{s}/{d}/{p} ({}): {a} vs {b}",
                    isa.name()
                );
            }
        }
        let mut cols = vec![f32::NAN; k * k * g.oh * g.ow];
        im2col(&inp, 1, &g, 0, g.oh, &mut cols);
        for (j, b) in want.iter().enumerate() {
            let a: f32 = (0..k * k).map(|r| w[r] * cols[r * g.oh * g.ow + j]).sum();
            assert!((a - b).abs() < 1e-4, "im2col {k}/{s}/{d}/{p}: {a} vs {b}");
        }
    }
}

#[test]
fn transposes_match_a_naive_gather() {
    // [outer][a][b] read as [outer][b][a] (the last two axes swapped), with sizes that
    // leave partial 16x16 blocks, and a start offset.
    for &(outer, a, b) in &[
        (1usize, 85usize, 3549usize),
        (2, 37, 21),
        (1, 16, 16),
        (1, 3, 40),
    ] {
        let start = 5;
        let x: Vec<f32> = (0..start + outer * a * b).map(|i| i as f32).collect();
        let shape = [outer, b, a];
        let st = [(a * b) as isize, 1, b as isize];
        for isa in [Isa::detect(), Isa::PORTABLE] {
            let mut y = vec![f32::NAN; outer * a * b];
            gather_strided(isa, &x, start, &st, &shape, &mut y);
            for o in 0..outer {
                for i in 0..b {
                    for j in 0..a {
                        assert_eq!(
                            y[(o * b + i) * a + j],
                            x[start + o * a * b + j * b + i],
                            "{outer}x{a}x{b} at {o},{i},{j} ({})",
                            isa.name()
                        );
                    }
                }
            }
        }
    }
}

#[test]
fn separable_maxpool_matches_a_naive_one() {
    let g = window(5, 1, 1, 2, 9, 7);
    let inp: Vec<f32> = (0..63).map(|i| ((i * 29) % 31) as f32).collect();
    let mut out = vec![0.0; g.oh * g.ow];
    maxpool_plane(&inp, &g, &mut Vec::new(), &mut out);
    for oy in 0..g.oh {
        for ox in 0..g.ow {
            let mut m = f32::NEG_INFINITY;
            for iy in oy.saturating_sub(2)..(oy + 3).min(9) {
                for ix in ox.saturating_sub(2)..(ox + 3).min(7) {
                    m = m.max(inp[iy * 7 + ix]);
                }
            }
            assert_eq!(out[oy * g.ow + ox], m);
        }
    }
}

#[test]
fn broadcasting_binary_ops() {
    // [2,3] + [3] and [2,1] * [1,3]
    let a = [1.0, 2.0, 3.0, 4.0, 5.0, 6.0];
    let b = [10.0, 20.0, 30.0];
    let out = [2, 3];
    let mut y = [0.0; 6];
    binary(
        Isa::detect(),
        BinOp::Add,
        &a,
        &broadcast_strides(&[2, 3], &out),
        &b,
        &broadcast_strides(&[3], &out),
        &out,
        &mut y,
    );
    assert_eq!(y, [11.0, 22.0, 33.0, 14.0, 25.0, 36.0]);
    binary(
        Isa::PORTABLE,
        BinOp::Mul,
        &[2.0, 3.0],
        &broadcast_strides(&[2, 1], &out),
        &b,
        &broadcast_strides(&[1, 3], &out),
        &out,
        &mut y,
    );
    assert_eq!(y, [20.0, 40.0, 60.0, 30.0, 60.0, 90.0]);
}

#[test]
fn matmul_computes_a_product() {
    let (m, n, k) = (3, 5, 4);
    let a: Vec<f32> = (0..m * k).map(|i| i as f32).collect();
    let b: Vec<f32> = (0..k * n).map(|i| (i as f32) * 0.5 - 2.0).collect();
    let mut c = vec![f32::NAN; m * n];
    // SAFETY: buffers sized for the shapes.
    unsafe { matmul(m, n, k, c.as_mut_ptr(), n, a.as_ptr(), b.as_ptr(), n, 1) };
    for i in 0..m {
        for j in 0..n {
            let want: f32 = (0..k).map(|p| a[i * k + p] * b[p * n + j]).sum();
            assert!((c[i * n + j] - want).abs() < 1e-4);
        }
    }
}
