//! How far each motion source's warp is from a reference warp, frame by frame: the true warps when
//! the sequence has them (`gt/warps.txt`, `gmc_gt.txt`), else a chosen variant's.
//!
//! The error of a warp `w` against the reference `r` on a frame is the mean, over a 3×3 grid of image
//! points (corners, edge midpoints, centre), of `|w(p) − r(p)|` in pixels: it counts rotation, shift
//! and scale alike, and is the same for warps about the top-left origin (ECC, ORB) and about the
//! principal point (IMU). The identity's error is the reference motion itself ("no compensation").

use rotrack_core::Warp;

/// Summary of per-frame errors.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ErrorStats {
    /// Frames compared.
    pub frames: usize,
    /// Mean error.
    pub mean: f64,
    /// Median error.
    pub median: f64,
    /// 95th percentile (nearest rank).
    pub p95: f64,
    /// Largest error.
    pub max: f64,
}

impl ErrorStats {
    /// Statistics of `values` (the finite ones).
    pub fn of(values: impl Iterator<Item = f64>) -> Self {
        let mut v: Vec<f64> = values.filter(|x| x.is_finite()).collect();
        if v.is_empty() {
            return ErrorStats::default();
        }
        v.sort_by(f64::total_cmp);
        let n = v.len();
        let rank = |q: f64| v[((q * n as f64).ceil() as usize).clamp(1, n) - 1];
        ErrorStats {
            frames: n,
            mean: v.iter().sum::<f64>() / n as f64,
            median: if n % 2 == 1 {
                v[n / 2]
            } else {
                (v[n / 2 - 1] + v[n / 2]) / 2.0
            },
            p95: rank(0.95),
            max: v[n - 1],
        }
    }
}

/// The error series of one motion source (one or more variants with the same warps).
#[derive(Debug, Clone, PartialEq)]
pub struct SourceError {
    /// The variants whose warps these are (in plan order).
    pub variants: Vec<String>,
    /// `(frame, error px)` from frame 2 on (frame 1 has no motion).
    pub errors: Vec<(u32, f64)>,
    /// Their summary.
    pub stats: ErrorStats,
}

impl SourceError {
    /// Whether it equals the reference (an oracle that replays the true warps).
    pub fn is_exact(&self) -> bool {
        self.stats.max < 1e-9
    }

    /// The variants' names joined with ` = `.
    pub fn label(&self) -> String {
        self.variants.join(" = ")
    }
}

/// The 3×3 grid of points the error is averaged over.
fn grid(width: f64, height: f64) -> [(f64, f64); 9] {
    let (xs, ys) = ([0.0, width / 2.0, width], [0.0, height / 2.0, height]);
    let mut g = [(0.0, 0.0); 9];
    for (k, p) in g.iter_mut().enumerate() {
        *p = (xs[k % 3], ys[k / 3]);
    }
    g
}

/// The error (px) of `w` against `r` on an image of `width` × `height`.
pub fn warp_error(w: &Warp, r: &Warp, width: f64, height: f64) -> f64 {
    w.mean_distance_at(r, &grid(width, height))
}

/// Per-frame errors of `warps` (index `i` is frame `i + 1`) against `reference`, from frame 2 on,
/// over the frames both have.
pub fn error_series(
    warps: &[Warp],
    reference: &[Warp],
    width: f64,
    height: f64,
) -> Vec<(u32, f64)> {
    warps
        .iter()
        .zip(reference)
        .enumerate()
        .skip(1)
        .map(|(i, (w, r))| ((i + 1) as u32, warp_error(w, r, width, height)))
        .collect()
}

/// Whether two warp lists are the same (within 1e-9 px on the grid, every frame).
fn same(a: &[Warp], b: &[Warp], width: f64, height: f64) -> bool {
    a.len() == b.len()
        && a.iter()
            .zip(b)
            .all(|(x, y)| warp_error(x, y, width, height) < 1e-9)
}

/// The error series of every source in `sources` (`(variant, warps)`, plan order) against
/// `reference`; variants with the same warps are one source. Sorted by mean error, best first
/// (ties in plan order).
pub fn source_errors(
    sources: &[(String, &[Warp])],
    reference: &[Warp],
    width: f64,
    height: f64,
) -> Vec<SourceError> {
    let mut groups: Vec<(Vec<String>, &[Warp])> = Vec::new();
    for (name, warps) in sources {
        match groups
            .iter_mut()
            .find(|(_, w)| same(w, warps, width, height))
        {
            Some(g) => g.0.push(name.clone()),
            None => groups.push((vec![name.clone()], warps)),
        }
    }
    let mut out: Vec<SourceError> = groups
        .into_iter()
        .map(|(variants, warps)| {
            let errors = error_series(warps, reference, width, height);
            let stats = ErrorStats::of(errors.iter().map(|e| e.1));
            SourceError {
                variants,
                errors,
                stats,
            }
        })
        .collect();
    out.sort_by(|a, b| a.stats.mean.total_cmp(&b.stats.mean));
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use rotrack_core::Affine2;

    fn shift(dx: f64, dy: f64) -> Warp {
        Warp::Affine(Affine2::new([1.0, 0.0, dx, 0.0, 1.0, dy]))
    }

    #[test]
    fn the_error_of_a_shift_is_its_length_and_a_rotation_grows_away_from_its_centre() {
        let id = Warp::default();
        assert!((warp_error(&shift(3.0, 4.0), &id, 640.0, 480.0) - 5.0).abs() < 1e-12);
        assert!(warp_error(&shift(1.0, 1.0), &shift(1.0, 1.0), 640.0, 480.0) < 1e-12);
        // A small rotation about the top-left corner: the error at each grid point is θ·r.
        let t: f64 = 0.01;
        let rot = Warp::Affine(Affine2::new([
            t.cos(),
            -t.sin(),
            0.0,
            t.sin(),
            t.cos(),
            0.0,
        ]));
        let chord = 2.0 * (t / 2.0).sin();
        let expect = grid(640.0, 480.0)
            .iter()
            .map(|&(x, y)| chord * (x * x + y * y).sqrt())
            .sum::<f64>()
            / 9.0;
        assert!((warp_error(&rot, &id, 640.0, 480.0) - expect).abs() < 1e-9);
    }

    #[test]
    fn sources_with_the_same_warps_are_one_and_the_best_comes_first() {
        let truth: Vec<Warp> = (0..5).map(|i| shift(i as f64, 0.0)).collect();
        let near: Vec<Warp> = (0..5).map(|i| shift(i as f64 + 0.5, 0.0)).collect();
        let far: Vec<Warp> = (0..5).map(|i| shift(i as f64, 2.0)).collect();
        let sources = vec![
            ("far".to_string(), &far[..]),
            ("near".to_string(), &near[..]),
            ("near-too".to_string(), &near[..]),
        ];
        let s = source_errors(&sources, &truth, 640.0, 480.0);
        assert_eq!(s.len(), 2);
        assert_eq!(s[0].label(), "near = near-too");
        assert_eq!(s[0].errors.len(), 4);
        assert_eq!(s[0].errors[0].0, 2, "frame 1 has no motion and is left out");
        assert!((s[0].stats.mean - 0.5).abs() < 1e-12);
        assert!((s[1].stats.max - 2.0).abs() < 1e-12);
    }

    #[test]
    fn stats_are_mean_median_p95_and_max() {
        let s = ErrorStats::of((1..=20).map(|i| i as f64).chain([f64::NAN]));
        assert_eq!(s.frames, 20);
        assert_eq!(s.mean, 10.5);
        assert_eq!(s.median, 10.5);
        assert_eq!(s.p95, 19.0);
        assert_eq!(s.max, 20.0);
        assert_eq!(ErrorStats::of(std::iter::empty()), ErrorStats::default());
    }
}
