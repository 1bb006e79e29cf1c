//! The 3D target point with and without robot motion compensation (the paper's Fig. 7) and its x
//! over frames per track id (Fig. 8), computed from the `(frame, id, xyz)` points of two runs.
//!
//! The target is the longest track of the run with RMC (ties: the smallest id). Its counterpart in
//! the run without RMC is the track whose point is nearest to the target's on the most frames
//! (within [`MATCH_DIST_M`]); the two are compared on the frames both have a point on.

use std::collections::BTreeMap;

use rotrack_io::rgbd::GtPoint;

/// One 3D point of a run: `(frame, track id, camera-frame xyz in metres)`.
pub type Point = (u32, u64, [f64; 3]);

/// The points with a depth (`z > 0`): a track without depth on a frame reports the camera origin,
/// which is no position of the target.
pub fn with_depth(points: &[Point]) -> Vec<Point> {
    points.iter().filter(|p| p.2[2] > 0.0).copied().collect()
}

/// A track counts as the same target on a frame when its point is nearer than this (m).
pub const MATCH_DIST_M: f64 = 1.0;

/// Summary of per-frame differences `a − b`.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct DiffStats {
    /// Frames compared.
    pub frames: usize,
    /// Mean difference (signed), m.
    pub mean: f64,
    /// Mean squared difference, m².
    pub mse: f64,
    /// Largest absolute difference, m.
    pub max_abs: f64,
}

impl DiffStats {
    /// Statistics of the differences `d`.
    pub fn of(d: impl Iterator<Item = f64>) -> Self {
        let (mut n, mut s, mut s2, mut m) = (0usize, 0.0, 0.0, 0.0f64);
        for v in d {
            n += 1;
            s += v;
            s2 += v * v;
            m = m.max(v.abs());
        }
        if n == 0 {
            return DiffStats::default();
        }
        DiffStats {
            frames: n,
            mean: s / n as f64,
            mse: s2 / n as f64,
            max_abs: m,
        }
    }
}

/// The target's x with and without RMC, frame by frame.
#[derive(Debug, Clone, PartialEq)]
pub struct XComparison {
    /// The variant with RMC.
    pub with: String,
    /// The variant without.
    pub without: String,
    /// The target's track id in `with`.
    pub track_with: u64,
    /// Its counterpart's id in `without`.
    pub track_without: u64,
    /// `(frame, x with, x without)` on the frames both tracks have a point.
    pub frames: Vec<(u32, f64, f64)>,
    /// Of `x with − x without`.
    pub stats: DiffStats,
    /// The ground-truth person nearest to the target on most frames, with its `(frame, x)` over the
    /// target's frames, when the sequence has `gt/points.csv`.
    pub truth: Option<(u64, Vec<(u32, f64)>)>,
}

impl XComparison {
    /// Mean |x − true x| of the run with RMC and of the run without, over the compared frames that
    /// have a true point.
    pub fn truth_errors(&self) -> Option<(f64, f64)> {
        let (_, t) = self.truth.as_ref()?;
        let t: BTreeMap<u32, f64> = t.iter().copied().collect();
        let (mut n, mut a, mut b) = (0usize, 0.0, 0.0);
        for &(f, xw, xo) in &self.frames {
            if let Some(x) = t.get(&f) {
                n += 1;
                a += (xw - x).abs();
                b += (xo - x).abs();
            }
        }
        (n > 0).then(|| (a / n as f64, b / n as f64))
    }
}

fn dist(a: &[f64; 3], b: &[f64; 3]) -> f64 {
    ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt()
}

/// The id with the most points (ties: the smallest id).
pub fn longest_track(points: &[Point]) -> Option<u64> {
    let mut counts: BTreeMap<u64, usize> = BTreeMap::new();
    for p in points {
        *counts.entry(p.1).or_default() += 1;
    }
    counts
        .iter()
        .max_by_key(|(id, n)| (**n, std::cmp::Reverse(**id)))
        .map(|(id, _)| *id)
}

/// The key whose position is nearest to `xyz` among `candidates`, if nearer than `max`.
fn nearest<K: Copy>(
    xyz: &[f64; 3],
    candidates: impl Iterator<Item = (K, [f64; 3])>,
    max: f64,
) -> Option<K> {
    candidates
        .map(|(k, p)| (k, dist(&p, xyz)))
        .filter(|(_, d)| *d < max)
        .min_by(|a, b| a.1.total_cmp(&b.1))
        .map(|(k, _)| k)
}

/// Of the ids `votes` names, the one named most often (ties: the smallest).
fn winner(votes: BTreeMap<u64, usize>) -> Option<u64> {
    votes
        .iter()
        .max_by_key(|(id, n)| (**n, std::cmp::Reverse(**id)))
        .map(|(id, _)| *id)
}

/// The track of `others` that is the target (`target`: one track's points) on the most frames.
pub fn matching_track(target: &[Point], others: &[Point]) -> Option<u64> {
    let mut by_frame: BTreeMap<u32, Vec<(u64, [f64; 3])>> = BTreeMap::new();
    for &(f, id, xyz) in others {
        by_frame.entry(f).or_default().push((id, xyz));
    }
    let mut votes: BTreeMap<u64, usize> = BTreeMap::new();
    for (f, _, xyz) in target {
        if let Some(c) = by_frame.get(f) {
            if let Some(id) = nearest(xyz, c.iter().copied(), MATCH_DIST_M) {
                *votes.entry(id).or_default() += 1;
            }
        }
    }
    winner(votes)
}

/// The ground-truth person nearest to `target`'s points on the most frames.
pub fn truth_person(target: &[Point], gt: &[GtPoint]) -> Option<u64> {
    let mut by_frame: BTreeMap<u32, Vec<(u64, [f64; 3])>> = BTreeMap::new();
    for g in gt {
        by_frame.entry(g.frame).or_default().push((g.id, g.xyz));
    }
    let mut votes: BTreeMap<u64, usize> = BTreeMap::new();
    for (f, _, xyz) in target {
        if let Some(c) = by_frame.get(f) {
            if let Some(id) = nearest(xyz, c.iter().copied(), f64::INFINITY) {
                *votes.entry(id).or_default() += 1;
            }
        }
    }
    winner(votes)
}

/// One track's points, in frame order.
pub fn track(points: &[Point], id: u64) -> Vec<Point> {
    let mut t: Vec<Point> = points.iter().filter(|p| p.1 == id).copied().collect();
    t.sort_by_key(|p| p.0);
    t
}

/// Compares the target of the run `with` (RMC) to its counterpart in the run `without`; `None`
/// when `with` has no points or no track of `without` matches.
pub fn compare_x(
    with: (&str, &[Point]),
    without: (&str, &[Point]),
    gt: Option<&[GtPoint]>,
) -> Option<XComparison> {
    let track_with = longest_track(with.1)?;
    let target = track(with.1, track_with);
    let track_without = matching_track(&target, without.1)?;
    let other: BTreeMap<u32, f64> = track(without.1, track_without)
        .iter()
        .map(|p| (p.0, p.2[0]))
        .collect();
    let frames: Vec<(u32, f64, f64)> = target
        .iter()
        .filter_map(|p| other.get(&p.0).map(|&xo| (p.0, p.2[0], xo)))
        .collect();
    let stats = DiffStats::of(frames.iter().map(|f| f.1 - f.2));
    let truth = gt.and_then(|gt| {
        let id = truth_person(&target, gt)?;
        let (f0, f1) = (target.first()?.0, target.last()?.0);
        let mut xs: Vec<(u32, f64)> = gt
            .iter()
            .filter(|g| g.id == id && g.frame >= f0 && g.frame <= f1)
            .map(|g| (g.frame, g.xyz[0]))
            .collect();
        xs.sort_by_key(|p| p.0);
        Some((id, xs))
    });
    Some(XComparison {
        with: with.0.to_string(),
        without: without.0.to_string(),
        track_with,
        track_without,
        frames,
        stats,
        truth,
    })
}

/// x of one track over its frames (the paper's Fig. 8, as numbers).
#[derive(Debug, Clone, PartialEq)]
pub struct IdSpan {
    /// Track id.
    pub id: u64,
    /// Frames with a point.
    pub frames: usize,
    /// First frame.
    pub first: u32,
    /// Last frame.
    pub last: u32,
    /// Mean x, m.
    pub x_mean: f64,
    /// Smallest x, m.
    pub x_min: f64,
    /// Largest x, m.
    pub x_max: f64,
}

/// Every track's x span, by first frame (then id).
pub fn x_per_id(points: &[Point]) -> Vec<IdSpan> {
    let mut by_id: BTreeMap<u64, Vec<(u32, f64)>> = BTreeMap::new();
    for &(f, id, xyz) in points {
        by_id.entry(id).or_default().push((f, xyz[0]));
    }
    let mut out: Vec<IdSpan> = by_id
        .into_iter()
        .map(|(id, v)| IdSpan {
            id,
            frames: v.len(),
            first: v.iter().map(|p| p.0).min().unwrap_or(0),
            last: v.iter().map(|p| p.0).max().unwrap_or(0),
            x_mean: v.iter().map(|p| p.1).sum::<f64>() / v.len() as f64,
            x_min: v.iter().map(|p| p.1).fold(f64::INFINITY, f64::min),
            x_max: v.iter().map(|p| p.1).fold(f64::NEG_INFINITY, f64::max),
        })
        .collect();
    out.sort_by_key(|s| (s.first, s.id));
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_target_is_matched_to_the_nearest_track_and_compared_on_common_frames() {
        // With RMC: track 1 (10 frames) at x = 0.1·f, track 2 (3 frames) far away.
        let mut with: Vec<Point> = (1..=10)
            .map(|f| (f, 1, [0.1 * f as f64, 0.0, 3.0]))
            .collect();
        with.extend((1..=3).map(|f| (f, 2, [5.0, 0.0, 3.0])));
        // Without: the target is track 7 on frames 3..=12, 0.05 m to the right; track 8 near track 2.
        let mut without: Vec<Point> = (3..=12)
            .map(|f| (f, 7, [0.1 * f as f64 + 0.05, 0.0, 3.0]))
            .collect();
        without.extend((1..=10).map(|f| (f, 8, [5.1, 0.0, 3.0])));
        let c = compare_x(("rmc", &with), ("none", &without), None).unwrap();
        assert_eq!((c.track_with, c.track_without), (1, 7));
        assert_eq!(c.frames.len(), 8);
        assert_eq!(c.frames[0].0, 3);
        assert!((c.stats.mean + 0.05).abs() < 1e-12);
        assert!((c.stats.mse - 0.0025).abs() < 1e-12);
        assert!((c.stats.max_abs - 0.05).abs() < 1e-12);
        assert_eq!(c.truth_errors(), None);
    }

    #[test]
    fn no_counterpart_no_comparison() {
        let with: Vec<Point> = vec![(1, 1, [0.0; 3])];
        let far: Vec<Point> = vec![(1, 3, [9.0, 0.0, 0.0])];
        assert_eq!(compare_x(("a", &with), ("b", &far), None), None);
        assert_eq!(compare_x(("a", &[]), ("b", &far), None), None);
    }

    #[test]
    fn truth_errors_use_the_nearest_person() {
        let with: Vec<Point> = (1..=4).map(|f| (f, 1, [1.0, 0.0, 2.0])).collect();
        let without: Vec<Point> = (1..=4).map(|f| (f, 2, [1.2, 0.0, 2.0])).collect();
        let gt: Vec<GtPoint> = (1..=4)
            .flat_map(|f| {
                [(5, 1.1), (6, -3.0)].map(|(id, x)| GtPoint {
                    frame: f,
                    id,
                    xyz: [x, 0.0, 2.0],
                    uv: (0.0, 0.0),
                    visibility: 1.0,
                })
            })
            .collect();
        let c = compare_x(("a", &with), ("b", &without), Some(&gt)).unwrap();
        assert_eq!(c.truth.as_ref().unwrap().0, 5);
        let (a, b) = c.truth_errors().unwrap();
        assert!((a - 0.1).abs() < 1e-12 && (b - 0.1).abs() < 1e-12);
    }

    #[test]
    fn spans_per_id() {
        let pts: Vec<Point> = vec![
            (5, 2, [1.0, 0.0, 0.0]),
            (6, 2, [3.0, 0.0, 0.0]),
            (1, 9, [-1.0, 0.0, 0.0]),
        ];
        let s = x_per_id(&pts);
        assert_eq!(s[0].id, 9);
        assert_eq!(
            s[1],
            IdSpan {
                id: 2,
                frames: 2,
                first: 5,
                last: 6,
                x_mean: 2.0,
                x_min: 1.0,
                x_max: 3.0
            }
        );
    }
}
