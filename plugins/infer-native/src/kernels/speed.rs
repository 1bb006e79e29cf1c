//! Kernel throughput, printed by ignored tests.

use super::*;

/// Not an assertion: prints the depthwise kernel's speed (`-- --ignored --nocapture`).
#[test]
#[ignore]
fn depthwise_throughput() {
    for &(s, ih) in &[
        (1usize, 52usize),
        (2, 208),
        (1, 104),
        (1, 13),
        (1, 26),
        (2, 26),
    ] {
        let oh = (ih + 2 - 3) / s + 1;
        let g = Window {
            kh: 3,
            kw: 3,
            sh: s,
            sw: s,
            dh: 1,
            dw: 1,
            pt: 1,
            pl: 1,
            ih,
            iw: ih,
            oh,
            ow: oh,
        };
        let inp: Vec<f32> = (0..ih * ih).map(|i| (i % 13) as f32).collect();
        let w = [0.1f32; 9];
        let mut out = vec![0.0; oh * oh];
        let mut phase = Vec::new();
        let dw = Depthwise::new(&g, Isa::detect());
        for act in [Act::None, Act::Silu] {
            let mut best = f64::MAX;
            for _ in 0..50 {
                let t = std::time::Instant::now();
                dw.plane(&inp, &w, 0.0, act, &mut out, &mut phase, 0..oh);
                best = best.min(t.elapsed().as_secs_f64());
            }
            eprintln!(
                "dw s{s} {ih}x{ih} {act:?}: {:.1} us/plane, {:.2} ns/output",
                best * 1e6,
                best * 1e9 / (oh * oh) as f64
            );
        }
    }
}
