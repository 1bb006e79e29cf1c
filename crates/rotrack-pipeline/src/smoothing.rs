//! The smoothing stage (stage 3): a motion compensator's warp smoothed over frames, for any
//! compensator (`[motion.smoother]` works for `imu`, `ecc`, `orb`, `sof`, `replay`, ...), and the
//! look-ahead queue of the frames waiting for their smoothed warp ([`Smoothing`]).
//!
//! A smoother filters vectors, so each warp goes through a chart and back:
//! - an **affine** warp `[L | t]` becomes `(φ, ln sx, ln sy, m, u, v)`: the linear part as a
//!   rotation by `φ` times an upper-triangular `[[sx, m], [0, sy]]`, and the shift `(u, v)` of the
//!   pivot (the principal point when the frame has intrinsics, else the image centre). For the
//!   RMC affine with `roll_origin = "principal-point"` (a roll about the principal point plus a
//!   shift) these are exactly its `(φ, tx, ty)` with unit scales and no shear, so smoothing here is
//!   smoothing those parameters; with the paper's top-left roll origin the shift `(u, v)` also
//!   holds the roll's displacement of the principal point. An affine that flips the image is smoothed entry by entry;
//! - a **homography** that is a pure camera rotation for the frame's intrinsics (`K R K⁻¹`, as the
//!   IMU's `rotation` model makes) becomes the rotation vector of `R`, smoothed on SO(3); any other
//!   homography is smoothed entry by entry (normalised to `h22 = 1`).
//!
//! When the chart changes between frames (another warp kind), the smoother starts afresh.
//!
//! A centred smoother outputs the smoothed value of the sample `delay` frames back. A run over a
//! recorded sequence compensates that: the pipeline looks `delay` frames ahead (it tracks frame `k`
//! once the warp of frame `k + delay` is known; [`Smoothing`] keeps the frames waiting) and, at the
//! end, evaluates the last window for the remaining frames ([`Smoother::flush`]). Online use cannot
//! look ahead, so a smoother with a delay is refused there with an error naming it.

use std::collections::VecDeque;

use rotrack_core::rotation::{
    camera_matrices, det3, exp_so3, log_so3, mat_mul, orthonormality_error, rotation_homography,
};
use rotrack_core::{Affine2, Error, Frame, Intrinsics, Result, Smoother, Warp};

/// Where a warp's chart is anchored, from the frame it was estimated on.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Chart {
    /// `(φ, ln sx, ln sy, m, u, v)` about the pivot.
    Similarity { pivot: (f64, f64) },
    /// The six entries of an affine.
    AffineEntries,
    /// The rotation vector of `R` in `H = K R K⁻¹`.
    Rotation { k: Intrinsics },
    /// The eight entries of a homography with `h22 = 1`.
    HomographyEntries,
}

impl Chart {
    fn channels(&self) -> usize {
        match self {
            Chart::Similarity { .. } | Chart::AffineEntries => 6,
            Chart::Rotation { .. } => 3,
            Chart::HomographyEntries => 8,
        }
    }

    /// Whether two charts give compatible coordinates (a smoother's history can continue).
    fn same_kind(&self, other: &Chart) -> bool {
        std::mem::discriminant(self) == std::mem::discriminant(other)
    }
}

/// The chart and coordinates of `warp` estimated on `frame`.
fn to_chart(warp: &Warp, frame: &Frame) -> (Chart, Vec<f64>) {
    match warp {
        Warp::Affine(a) => {
            let [[a00, a01, tx], [a10, a11, ty]] = a.m;
            let phi = a10.atan2(a00);
            let sx = a00.hypot(a10);
            let (s, c) = phi.sin_cos();
            let shear = c * a01 + s * a11;
            let sy = -s * a01 + c * a11;
            if !(sx > 0.0 && sy > 0.0) {
                return (Chart::AffineEntries, vec![a00, a01, tx, a10, a11, ty]);
            }
            let pivot = match frame.intrinsics {
                Some(k) => (k.cx, k.cy),
                None => (frame.width as f64 / 2.0, frame.height as f64 / 2.0),
            };
            let (px, py) = pivot;
            let u = a00 * px + a01 * py + tx - px;
            let v = a10 * px + a11 * py + ty - py;
            (
                Chart::Similarity { pivot },
                vec![phi, sx.ln(), sy.ln(), shear, u, v],
            )
        }
        Warp::Homography(h) => {
            if let Some(k) = frame.intrinsics {
                let (kk, kinv) = camera_matrices(&k);
                let m = mat_mul(&mat_mul(&kinv, h), &kk);
                let det = det3(&m);
                if det > 0.0 {
                    let s = det.cbrt();
                    let r = m.map(|row| row.map(|x| x / s));
                    if orthonormality_error(&r) < 1e-9 {
                        return (Chart::Rotation { k }, log_so3(&r).to_vec());
                    }
                }
            }
            let s = if h[2][2].abs() > 1e-12 { h[2][2] } else { 1.0 };
            let e: Vec<f64> = h.iter().flatten().take(8).map(|x| x / s).collect();
            (Chart::HomographyEntries, e)
        }
    }
}

/// The warp of chart coordinates `p`.
fn from_chart(chart: &Chart, p: &[f64]) -> Warp {
    match *chart {
        Chart::Similarity { pivot: (px, py) } => {
            let (phi, sx, sy, shear, u, v) = (p[0], p[1].exp(), p[2].exp(), p[3], p[4], p[5]);
            let (s, c) = phi.sin_cos();
            let (a00, a01, a10, a11) = (c * sx, c * shear - s * sy, s * sx, s * shear + c * sy);
            let tx = px + u - (a00 * px + a01 * py);
            let ty = py + v - (a10 * px + a11 * py);
            Warp::Affine(Affine2 {
                m: [[a00, a01, tx], [a10, a11, ty]],
            })
        }
        Chart::AffineEntries => Warp::Affine(Affine2 {
            m: [[p[0], p[1], p[2]], [p[3], p[4], p[5]]],
        }),
        Chart::Rotation { k } => {
            Warp::Homography(rotation_homography(&k, &exp_so3(&[p[0], p[1], p[2]])))
        }
        Chart::HomographyEntries => {
            Warp::Homography([[p[0], p[1], p[2]], [p[3], p[4], p[5]], [p[6], p[7], 1.0]])
        }
    }
}

/// One frame's warp waiting in [`WarpSmoother`] for its turn.
#[derive(Debug, Clone, Copy)]
enum Queued {
    /// Passed through unsmoothed (the first frame, a fallback).
    Raw(Warp),
    /// Fed to the smoother in this chart; the raw warp is kept in case no value comes back.
    Smoothed(Chart, Warp),
}

/// Smooths the warps of consecutive frames through a [`Smoother`], in frame order.
pub struct WarpSmoother {
    smoother: Box<dyn Smoother>,
    /// Frames whose warp is not out yet, oldest first.
    queue: VecDeque<Queued>,
    /// Smoothed values that came back for the oldest `Smoothed` entries of the queue.
    ready: VecDeque<Vec<f64>>,
    /// Samples fed to the smoother since its history began.
    fed: usize,
    last: Option<Chart>,
}

impl std::fmt::Debug for WarpSmoother {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("WarpSmoother")
            .field("delay", &self.smoother.delay())
            .field("queued", &self.queue.len())
            .finish()
    }
}

impl WarpSmoother {
    /// Wraps a smoother.
    pub fn new(smoother: Box<dyn Smoother>) -> Self {
        WarpSmoother {
            smoother,
            queue: VecDeque::new(),
            ready: VecDeque::new(),
            fed: 0,
            last: None,
        }
    }

    /// How many frames the smoothed warp lags the estimated one.
    pub fn delay(&self) -> usize {
        self.smoother.delay()
    }

    /// Pushes the warp estimated on `frame` (`measured = false` for a warp that measured nothing:
    /// the first frame, or a fallback to the identity, which is passed through and not fed to the
    /// smoother); returns the warps that are final now, in frame order (none while the smoother's
    /// delay is not yet covered; several after a change of chart).
    pub fn push(&mut self, warp: &Warp, frame: &Frame, measured: bool) -> Vec<Warp> {
        if !measured {
            self.queue.push_back(Queued::Raw(*warp));
            return self.drain();
        }
        let (chart, p) = to_chart(warp, frame);
        if self.last.is_some_and(|c| !c.same_kind(&chart)) {
            self.end_history();
        }
        self.last = Some(chart);
        self.queue.push_back(Queued::Smoothed(chart, *warp));
        let s = self.smoother.smooth(&p);
        self.fed += 1;
        if self.fed > self.smoother.delay() {
            self.ready.push_back(s);
        }
        self.drain()
    }

    /// The warps still queued at the end of a sequence, in frame order; the history restarts.
    pub fn flush(&mut self) -> Vec<Warp> {
        self.end_history();
        let mut out = self.drain();
        // Nothing should be left; should a smoother owe more than it returned, the raw warps.
        out.extend(self.queue.drain(..).map(|q| match q {
            Queued::Raw(w) | Queued::Smoothed(_, w) => w,
        }));
        out
    }

    /// Collects the values the smoother still owes and starts a new history.
    fn end_history(&mut self) {
        self.ready.extend(self.smoother.flush());
        self.smoother.reset();
        self.fed = 0;
        self.last = None;
    }

    fn drain(&mut self) -> Vec<Warp> {
        let mut out = Vec::new();
        while let Some(front) = self.queue.front() {
            match *front {
                Queued::Raw(w) => out.push(w),
                Queued::Smoothed(chart, _) => match self.ready.pop_front() {
                    Some(s) => out.push(from_chart(&chart, &s[..chart.channels()])),
                    None => break,
                },
            }
            self.queue.pop_front();
        }
        out
    }
}

/// The smoothing stage of a pipeline: the optional [`WarpSmoother`] and the look-ahead queue of
/// the frames (`T`: whatever the later stages need of them) waiting for their final warp.
pub struct Smoothing<T> {
    smoother: Option<WarpSmoother>,
    /// Whether a smoother may delay (a recorded sequence, where the pipeline can look ahead).
    lookahead: bool,
    /// Frames pushed and not released yet, oldest first.
    pending: VecDeque<T>,
}

impl<T> std::fmt::Debug for Smoothing<T> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Smoothing")
            .field("smoother", &self.smoother)
            .field("lookahead", &self.lookahead)
            .field("pending", &self.pending.len())
            .finish()
    }
}

impl<T> Smoothing<T> {
    /// The stage with `smoother` (none: each warp is final at once); `lookahead` when the frames
    /// come from a recorded sequence, so that a delaying smoother's frames may wait.
    pub fn new(smoother: Option<WarpSmoother>, lookahead: bool) -> Self {
        Smoothing {
            smoother,
            lookahead,
            pending: VecDeque::new(),
        }
    }

    /// How many frames the stage looks ahead (the smoother's delay; 0 live or without one).
    pub fn lookahead(&self) -> usize {
        match &self.smoother {
            Some(s) if self.lookahead => s.delay(),
            _ => 0,
        }
    }

    /// Pushes the warp estimated on `frame` (see [`WarpSmoother::push`] for `measured`) with the
    /// frame's item, made once the smoother has taken the warp; returns the frames whose final
    /// warp is known now, oldest first, each with that warp.
    pub fn push(
        &mut self,
        warp: &Warp,
        frame: &Frame,
        measured: bool,
        item: impl FnOnce() -> T,
    ) -> Result<Vec<(T, Warp)>> {
        let warps = match self.smoother.as_mut() {
            Some(s) => s.push(warp, frame, measured),
            None => vec![*warp],
        };
        self.pending.push_back(item());
        self.release(warps)
    }

    /// At the end of a sequence: the frames still waiting, each with its final warp.
    pub fn flush(&mut self) -> Result<Vec<(T, Warp)>> {
        let warps = self
            .smoother
            .as_mut()
            .map(WarpSmoother::flush)
            .unwrap_or_default();
        self.release(warps)
    }

    /// Pairs each final warp with the oldest waiting frame.
    fn release(&mut self, warps: Vec<Warp>) -> Result<Vec<(T, Warp)>> {
        warps
            .into_iter()
            .map(|w| {
                let item = self.pending.pop_front().ok_or_else(|| {
                    Error::component(
                        "pipeline",
                        "internal: a smoothed warp came back for no waiting frame",
                    )
                })?;
                Ok((item, w))
            })
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rotrack_core::PassThrough;

    fn frame(k: Option<Intrinsics>) -> Frame {
        Frame {
            index: 1,
            width: 640,
            height: 480,
            intrinsics: k,
            ..Default::default()
        }
    }

    const K: Intrinsics = Intrinsics {
        fx: 600.0,
        fy: 610.0,
        cx: 330.0,
        cy: 236.0,
    };

    fn close(a: &Warp, b: &Warp, tol: f64) -> bool {
        let (x, y) = match (a, b) {
            (Warp::Affine(a), Warp::Affine(b)) => (
                a.m.iter().flatten().copied().collect::<Vec<_>>(),
                b.m.iter().flatten().copied().collect::<Vec<_>>(),
            ),
            (Warp::Homography(a), Warp::Homography(b)) => (
                a.iter().flatten().copied().collect(),
                b.iter().flatten().copied().collect(),
            ),
            _ => return false,
        };
        x.iter().zip(&y).all(|(p, q)| (p - q).abs() <= tol)
    }

    #[test]
    fn charts_round_trip() {
        let (s, c) = 0.02f64.sin_cos();
        // The paper's affine about the principal point: φ, tx, ty come out as the chart.
        let (ox, oy) = (K.cx, K.cy);
        let paper = Warp::Affine(Affine2 {
            m: [
                [c, -s, ox - (c * ox - s * oy) + 3.5],
                [s, c, oy - (s * ox + c * oy) - 1.25],
            ],
        });
        let (chart, p) = to_chart(&paper, &frame(Some(K)));
        assert!(matches!(chart, Chart::Similarity { .. }));
        assert!((p[0] - 0.02).abs() < 1e-15 && p[1].abs() < 1e-15 && p[2].abs() < 1e-15);
        assert!(p[3].abs() < 1e-15 && (p[4] - 3.5).abs() < 1e-9 && (p[5] + 1.25).abs() < 1e-9);
        assert!(close(&from_chart(&chart, &p), &paper, 1e-9));
        // A general affine (scale, shear) and a flip.
        for m in [
            [[1.02, 0.03, -4.0], [-0.01, 0.97, 2.0]],
            [[-1.0, 0.0, 640.0], [0.0, 1.0, 0.0]],
        ] {
            let w = Warp::Affine(Affine2 { m });
            let (chart, p) = to_chart(&w, &frame(None));
            assert!(close(&from_chart(&chart, &p), &w, 1e-9), "{m:?}");
        }
        // A rotation homography and a general one.
        let r = exp_so3(&[0.01, -0.02, 0.005]);
        let w = Warp::Homography(rotation_homography(&K, &r));
        let (chart, p) = to_chart(&w, &frame(Some(K)));
        assert!(matches!(chart, Chart::Rotation { .. }));
        assert!((p[0] - 0.01).abs() < 1e-12 && (p[1] + 0.02).abs() < 1e-12);
        assert!(close(&from_chart(&chart, &p), &w, 1e-9));
        let g = Warp::Homography([[1.01, 0.02, 3.0], [0.0, 0.99, -2.0], [1e-5, 0.0, 1.0]]);
        let (chart, p) = to_chart(&g, &frame(Some(K)));
        assert_eq!(chart, Chart::HomographyEntries);
        assert!(close(&from_chart(&chart, &p), &g, 1e-12));
    }

    #[test]
    fn pass_through_smoothing_changes_nothing() {
        let mut s = WarpSmoother::new(Box::new(PassThrough));
        let w = Warp::Affine(Affine2 {
            m: [[1.0, 0.0, 2.0], [0.0, 1.0, -3.0]],
        });
        let out = s.push(&w, &frame(Some(K)), true);
        assert_eq!(out.len(), 1);
        assert!(close(&out[0], &w, 1e-12));
        // A homography after an affine: the history restarts and nothing is lost.
        let h = Warp::Homography([[1.0, 0.0, 1.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]);
        let out = s.push(&h, &frame(None), true);
        assert_eq!(out.len(), 1);
        assert!(close(&out[0], &h, 1e-12));
        assert!(s.flush().is_empty());
    }

    /// A centred 3-sample mean (delay 1) that owes the mean of the last two at the end.
    #[derive(Default)]
    struct Mean3(Vec<Vec<f64>>);

    impl Smoother for Mean3 {
        fn smooth(&mut self, sample: &[f64]) -> Vec<f64> {
            self.0.push(sample.to_vec());
            let tail = &self.0[self.0.len().saturating_sub(3)..];
            (0..sample.len())
                .map(|c| tail.iter().map(|v| v[c]).sum::<f64>() / tail.len() as f64)
                .collect()
        }
        fn reset(&mut self) {
            self.0.clear();
        }
        fn delay(&self) -> usize {
            1
        }
        fn flush(&mut self) -> Vec<Vec<f64>> {
            let tail = &self.0[self.0.len().saturating_sub(2)..];
            if tail.is_empty() {
                return Vec::new();
            }
            let n = tail[0].len();
            vec![(0..n)
                .map(|c| tail.iter().map(|v| v[c]).sum::<f64>() / tail.len() as f64)
                .collect()]
        }
    }

    fn shift(u: f64) -> Warp {
        Warp::Affine(Affine2 {
            m: [[1.0, 0.0, u], [0.0, 1.0, 0.0]],
        })
    }

    fn u_of(w: &Warp) -> f64 {
        match w {
            Warp::Affine(a) => a.m[0][2],
            Warp::Homography(_) => f64::NAN,
        }
    }

    #[test]
    fn a_delaying_smoother_keeps_frame_order_and_owes_nothing_at_the_end() {
        let mut s = WarpSmoother::new(Box::new(Mean3::default()));
        assert_eq!(s.delay(), 1);
        let f = frame(Some(K));
        // Frame 1 (not measured) passes through at once.
        let out = s.push(&shift(100.0), &f, false);
        assert_eq!(out.iter().map(u_of).collect::<Vec<_>>(), vec![100.0]);
        // Frame 2: its smoothed value needs frame 3.
        assert!(s.push(&shift(2.0), &f, true).is_empty());
        // Frame 3 releases frame 2 (the mean of 2 and 4 so far: the stream's first output is
        // the oldest sample's).
        let out = s.push(&shift(4.0), &f, true);
        assert_eq!(out.len(), 1);
        assert!((u_of(&out[0]) - 3.0).abs() < 1e-9, "{:?}", out);
        // A fallback frame waits behind frame 3, whose smoothed value is still owed.
        assert!(s.push(&shift(0.0), &f, false).is_empty());
        // Frame 5 releases frame 3 (mean of 2, 4, 6) and then the fallback frame 4, unsmoothed.
        let out = s.push(&shift(6.0), &f, true);
        let us: Vec<f64> = out.iter().map(u_of).collect();
        assert_eq!(us.len(), 2);
        assert!((us[0] - 4.0).abs() < 1e-9 && us[1] == 0.0, "{us:?}");
        // The end: frame 5 from the flush (mean of 4 and 6).
        let out = s.flush();
        assert_eq!(out.len(), 1);
        assert!((u_of(&out[0]) - 5.0).abs() < 1e-9);
        assert!(s.flush().is_empty());
    }

    #[test]
    fn the_look_ahead_queue_releases_each_frame_with_its_own_warp() {
        let f = frame(Some(K));
        let mut s = Smoothing::new(Some(WarpSmoother::new(Box::new(Mean3::default()))), true);
        assert_eq!(s.lookahead(), 1);
        let got = s.push(&shift(100.0), &f, false, || 1).unwrap();
        assert_eq!(
            got.iter().map(|(n, w)| (*n, u_of(w))).collect::<Vec<_>>(),
            [(1, 100.0)]
        );
        assert!(s.push(&shift(2.0), &f, true, || 2).unwrap().is_empty());
        let got = s.push(&shift(4.0), &f, true, || 3).unwrap();
        assert_eq!(got.len(), 1);
        assert_eq!(got[0].0, 2);
        assert!((u_of(&got[0].1) - 3.0).abs() < 1e-9);
        let got = s.flush().unwrap();
        // Frame 3 from the flush (the mean of 2 and 4).
        assert_eq!(got.iter().map(|(n, _)| *n).collect::<Vec<_>>(), [3]);
        assert!((u_of(&got[0].1) - 3.0).abs() < 1e-9);
        // Live (no look-ahead) reports no delay; without a smoother each warp is final at once.
        let live: Smoothing<u8> =
            Smoothing::new(Some(WarpSmoother::new(Box::new(Mean3::default()))), false);
        assert_eq!(live.lookahead(), 0);
        let mut none = Smoothing::new(None, true);
        let got = none.push(&shift(7.0), &f, true, || 'a').unwrap();
        assert_eq!((got[0].0, u_of(&got[0].1)), ('a', 7.0));
        assert!(none.flush().unwrap().is_empty());
    }
}
