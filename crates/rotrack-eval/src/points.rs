//! 3D tracking-point error for RGB-D sequences: the distance between the tracked 3D point of a
//! target and its true 3D point, summarised as median, RMSE and the fraction under a threshold
//! (0.1 m, the paper's depth-jump scale), for all frames and split by occluded and visible frames.
//!
//! Records are plain `(frame, id, estimate, truth, occluded)` tuples; pairing tracks with true
//! targets is the caller's business (e.g. through the CLEAR matches).

use serde::Serialize;

use crate::error::{EvalError, Result};

/// The default distance threshold of [`PointStats::frac_under`], in metres.
pub const DEFAULT_THRESHOLD_M: f64 = 0.1;

/// One tracked target on one frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PointRecord {
    /// 1-based frame.
    pub frame: u32,
    /// Track (or target) id.
    pub id: u64,
    /// The tracker's camera-frame point in metres; non-finite when it had none (e.g. no depth).
    pub estimate: [f64; 3],
    /// The true camera-frame point in metres.
    pub truth: [f64; 3],
    /// Whether the target is occluded on this frame (by the ground truth).
    pub occluded: bool,
}

/// Error statistics of a set of records.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct PointStats {
    /// Records with a finite estimate.
    pub count: usize,
    /// Records whose estimate was missing (non-finite); not in the other figures.
    pub missing: usize,
    /// Median distance in metres (mean of the two middle values for an even count; 0 when empty).
    pub median_m: f64,
    /// Root mean square distance in metres (0 when empty).
    pub rmse_m: f64,
    /// Fraction of distances strictly under the threshold (0 when empty).
    pub frac_under: f64,
}

/// [`PointStats`] for all records and for the occluded and visible ones.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct PointMetrics {
    /// The threshold of `frac_under`, in metres.
    pub threshold_m: f64,
    /// Every record.
    pub all: PointStats,
    /// Records on occluded frames.
    pub occluded: PointStats,
    /// Records on visible frames.
    pub visible: PointStats,
}

/// Euclidean distance between the estimate and the truth of a record.
pub fn point_distance(r: &PointRecord) -> f64 {
    let d: f64 = (0..3).map(|k| (r.estimate[k] - r.truth[k]).powi(2)).sum();
    d.sqrt()
}

/// Median of distances (sorts in place).
fn median(v: &mut [f64]) -> f64 {
    if v.is_empty() {
        return 0.0;
    }
    v.sort_by(f64::total_cmp);
    let n = v.len();
    if n % 2 == 1 {
        v[n / 2]
    } else {
        0.5 * (v[n / 2 - 1] + v[n / 2])
    }
}

/// Statistics of the records selected by `keep`.
fn stats(
    records: &[PointRecord],
    threshold_m: f64,
    keep: impl Fn(&PointRecord) -> bool,
) -> PointStats {
    let mut dist = Vec::new();
    let mut missing = 0;
    for r in records.iter().filter(|r| keep(r)) {
        if r.estimate.iter().all(|v| v.is_finite()) {
            dist.push(point_distance(r));
        } else {
            missing += 1;
        }
    }
    let count = dist.len();
    if count == 0 {
        return PointStats {
            count,
            missing,
            median_m: 0.0,
            rmse_m: 0.0,
            frac_under: 0.0,
        };
    }
    let rmse_m = (dist.iter().map(|d| d * d).sum::<f64>() / count as f64).sqrt();
    let frac_under = dist.iter().filter(|&&d| d < threshold_m).count() as f64 / count as f64;
    PointStats {
        count,
        missing,
        median_m: median(&mut dist),
        rmse_m,
        frac_under,
    }
}

/// Summarises the 3D point error, with [`DEFAULT_THRESHOLD_M`] as the threshold.
pub fn point_metrics(records: &[PointRecord]) -> Result<PointMetrics> {
    point_metrics_with(records, DEFAULT_THRESHOLD_M)
}

/// Summarises the 3D point error with a threshold in metres. A record with a non-finite true point
/// is an error naming its frame and id; one with a non-finite estimate counts as missing.
pub fn point_metrics_with(records: &[PointRecord], threshold_m: f64) -> Result<PointMetrics> {
    if let Some(r) = records
        .iter()
        .find(|r| !r.truth.iter().all(|v| v.is_finite()))
    {
        return Err(EvalError::Point {
            frame: r.frame,
            id: r.id,
            message: "the true point is not finite".into(),
        });
    }
    Ok(PointMetrics {
        threshold_m,
        all: stats(records, threshold_m, |_| true),
        occluded: stats(records, threshold_m, |r| r.occluded),
        visible: stats(records, threshold_m, |r| !r.occluded),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn rec(frame: u32, err: f64, occluded: bool) -> PointRecord {
        PointRecord {
            frame,
            id: 1,
            estimate: [err, 0.0, 2.0],
            truth: [0.0, 0.0, 2.0],
            occluded,
        }
    }

    #[test]
    fn splits_and_summarises() {
        let r = vec![
            rec(1, 0.02, false),
            rec(2, 0.04, false),
            rec(3, 0.3, true),
            rec(4, 0.05, true),
        ];
        let m = point_metrics(&r).unwrap();
        assert_eq!(m.all.count, 4);
        assert!((m.all.median_m - 0.045).abs() < 1e-12);
        let rmse = ((0.02f64.powi(2) + 0.04f64.powi(2) + 0.09 + 0.0025) / 4.0).sqrt();
        assert!((m.all.rmse_m - rmse).abs() < 1e-12);
        assert_eq!(m.all.frac_under, 0.75);
        assert_eq!(m.occluded.count, 2);
        assert_eq!(m.occluded.frac_under, 0.5);
        assert!((m.occluded.median_m - 0.175).abs() < 1e-12);
        assert_eq!(m.visible.frac_under, 1.0);
        assert!((m.visible.median_m - 0.03).abs() < 1e-12);
    }

    #[test]
    fn missing_estimates_and_bad_truth() {
        let mut r = vec![rec(1, 0.02, false), rec(2, f64::NAN, true)];
        let m = point_metrics(&r).unwrap();
        assert_eq!((m.all.count, m.all.missing), (1, 1));
        assert_eq!(
            (m.occluded.count, m.occluded.missing, m.occluded.median_m),
            (0, 1, 0.0)
        );
        r[0].truth[2] = f64::INFINITY;
        let e = point_metrics(&r).unwrap_err().to_string();
        assert!(e.contains("frame 1") && e.contains("track 1"), "{e}");
        let empty = point_metrics(&[]).unwrap();
        assert_eq!(empty.all.count, 0);
        assert!(!empty.all.rmse_m.is_nan());
    }
}
