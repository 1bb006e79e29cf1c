//! 3D tracking-point error for RGB-D sequences: the distance between the tracked 3D point of a
//! target and its true 3D point, summarised as median, 90th percentile, RMSE, the fraction under a
//! threshold (0.1 m, the paper's depth-jump scale) and the fraction of gross errors (over 0.5 m),
//! for all frames, split by occluded and visible frames, and split again by the point's source
//! (centre, kept offset, new mask, held, predicted, ...) so that a regression in the tails shows.
//!
//! Records are plain `(frame, id, estimate, truth, occluded)` tuples; pairing tracks with true
//! targets is the caller's business (e.g. through the CLEAR matches).

use rotrack_core::PointSource;
use serde::{Deserialize, Serialize};

use crate::error::{EvalError, Result};

/// The default distance threshold of [`PointStats::frac_under`], in metres.
pub const DEFAULT_THRESHOLD_M: f64 = 0.1;

/// An error over this many metres is gross ([`PointStats::frac_gross`]): the point is on another
/// surface, not on the target.
pub const GROSS_ERROR_M: f64 = 0.5;

/// One tracked target on one frame.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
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
    /// Where the tracker's point came from, when known.
    pub source: Option<PointSource>,
    /// The id of the true target the record was paired with (0 when unknown).
    pub truth_id: u64,
    /// The point's stated 1σ depth uncertainty in metres (`sigma_m` of the points file; 0 or NaN
    /// when the file has none).
    pub sigma_m: f64,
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
    /// 90th percentile of the distance in metres (linear interpolation between the order
    /// statistics; 0 when empty).
    pub p90_m: f64,
    /// Root mean square distance in metres (0 when empty).
    pub rmse_m: f64,
    /// Fraction of distances strictly under the threshold (0 when empty).
    pub frac_under: f64,
    /// Fraction of distances over [`GROSS_ERROR_M`] (0 when empty).
    pub frac_gross: f64,
    /// How well the stated uncertainty covers the error: the fraction of the records with a
    /// stated (positive) `sigma_m` whose depth error (estimate z less true z) is within 2σ; `None`
    /// when no record states one (files written before `sigma_m` read as 0). About 0.95 for a
    /// calibrated Gaussian σ; far less says the points are more certain than they are.
    pub within_2sigma: Option<f64>,
}

/// [`PointStats`] of the records of one point source on occluded or on visible frames.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct SourceStats {
    /// Whether these are the records whose true point is hidden.
    pub occluded: bool,
    /// The point source (`None`: records that did not say).
    pub source: Option<PointSource>,
    /// Their statistics.
    pub stats: PointStats,
}

/// [`PointStats`] for all records and for the occluded and visible ones.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct PointMetrics {
    /// The threshold of `frac_under`, in metres.
    pub threshold_m: f64,
    /// Every record.
    pub all: PointStats,
    /// Records on occluded frames.
    pub occluded: PointStats,
    /// Records on visible frames.
    pub visible: PointStats,
    /// Occluded records by source, then visible ones by source, in [`PointSource::ALL`] order
    /// (records without a source last); only the groups that have records.
    pub by_source: Vec<SourceStats>,
}

/// Euclidean distance between the estimate and the truth of a record.
pub fn point_distance(r: &PointRecord) -> f64 {
    let d: f64 = (0..3).map(|k| (r.estimate[k] - r.truth[k]).powi(2)).sum();
    d.sqrt()
}

/// Median of sorted distances.
fn median(v: &[f64]) -> f64 {
    if v.is_empty() {
        return 0.0;
    }
    let n = v.len();
    if n % 2 == 1 {
        v[n / 2]
    } else {
        0.5 * (v[n / 2 - 1] + v[n / 2])
    }
}

/// The `q` quantile of sorted distances, interpolating linearly between order statistics (numpy's
/// default); 0 when empty.
fn quantile(v: &[f64], q: f64) -> f64 {
    if v.is_empty() {
        return 0.0;
    }
    let pos = q * (v.len() - 1) as f64;
    let lo = pos.floor() as usize;
    let hi = pos.ceil() as usize;
    v[lo] + (v[hi] - v[lo]) * (pos - lo as f64)
}

/// Statistics of the records selected by `keep`.
fn stats(
    records: &[PointRecord],
    threshold_m: f64,
    keep: impl Fn(&PointRecord) -> bool,
) -> PointStats {
    let mut dist = Vec::new();
    let mut missing = 0;
    let (mut stated, mut covered) = (0usize, 0usize);
    for r in records.iter().filter(|r| keep(r)) {
        if r.estimate.iter().all(|v| v.is_finite()) {
            dist.push(point_distance(r));
            if r.sigma_m.is_finite() && r.sigma_m > 0.0 {
                stated += 1;
                covered += usize::from((r.estimate[2] - r.truth[2]).abs() <= 2.0 * r.sigma_m);
            }
        } else {
            missing += 1;
        }
    }
    let within_2sigma = (stated > 0).then(|| covered as f64 / stated as f64);
    let count = dist.len();
    if count == 0 {
        return PointStats {
            count,
            missing,
            median_m: 0.0,
            p90_m: 0.0,
            rmse_m: 0.0,
            frac_under: 0.0,
            frac_gross: 0.0,
            within_2sigma,
        };
    }
    dist.sort_by(f64::total_cmp);
    let rmse_m = (dist.iter().map(|d| d * d).sum::<f64>() / count as f64).sqrt();
    let frac =
        |f: &dyn Fn(f64) -> bool| dist.iter().filter(|&&d| f(d)).count() as f64 / count as f64;
    PointStats {
        count,
        missing,
        median_m: median(&dist),
        p90_m: quantile(&dist, 0.9),
        rmse_m,
        frac_under: frac(&|d| d < threshold_m),
        frac_gross: frac(&|d| d > GROSS_ERROR_M),
        within_2sigma,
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
    let sources = PointSource::ALL.into_iter().map(Some).chain([None]);
    let by_source = [true, false]
        .into_iter()
        .flat_map(|occluded| sources.clone().map(move |source| (occluded, source)))
        .filter_map(|(occluded, source)| {
            let stats = stats(records, threshold_m, |r| {
                r.occluded == occluded && r.source == source
            });
            (stats.count + stats.missing > 0).then_some(SourceStats {
                occluded,
                source,
                stats,
            })
        })
        .collect();
    Ok(PointMetrics {
        threshold_m,
        all: stats(records, threshold_m, |_| true),
        occluded: stats(records, threshold_m, |r| r.occluded),
        visible: stats(records, threshold_m, |r| !r.occluded),
        by_source,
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
            source: Some(if occluded {
                PointSource::Held
            } else {
                PointSource::Center
            }),
            truth_id: 1,
            sigma_m: f64::NAN,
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
        // Sorted 0.02, 0.04, 0.05, 0.3: the 0.9 quantile sits at 2.7 between 0.05 and 0.3.
        assert!(
            (m.all.p90_m - (0.05 + 0.7 * 0.25)).abs() < 1e-12,
            "{}",
            m.all.p90_m
        );
        assert_eq!(m.all.frac_gross, 0.0);
    }

    #[test]
    fn splits_by_source_and_counts_gross_errors() {
        let mut r = vec![
            rec(1, 0.02, false),
            rec(2, 0.9, true),
            rec(3, 0.1, true),
            rec(4, 2.0, false),
        ];
        r[3].source = Some(PointSource::KeptOffset);
        r[2].source = None;
        let m = point_metrics(&r).unwrap();
        assert_eq!(m.all.frac_gross, 0.5);
        let groups: Vec<_> = m
            .by_source
            .iter()
            .map(|g| (g.occluded, g.source, g.stats.count, g.stats.median_m))
            .collect();
        assert_eq!(
            groups,
            vec![
                (true, Some(PointSource::Held), 1, 0.9),
                (true, None, 1, 0.1),
                (false, Some(PointSource::Center), 1, 0.02),
                (false, Some(PointSource::KeptOffset), 1, 2.0),
            ]
        );
        assert_eq!(m.by_source[3].stats.frac_gross, 1.0);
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

    #[test]
    fn the_stated_sigma_is_scored_on_the_depth_error() {
        // Depth errors 0.1, 0.3 and 0.05 m with σ 0.1 m: 2σ covers the first and the last; a
        // record without σ is not counted.
        let mut r = vec![
            rec(1, 0.0, false),
            rec(2, 0.0, false),
            rec(3, 0.0, false),
            rec(4, 0.0, false),
        ];
        for (x, dz) in r.iter_mut().zip([0.1, 0.3, -0.05]) {
            x.estimate[2] += dz;
            x.sigma_m = 0.1;
        }
        let m = point_metrics(&r).unwrap();
        assert!((m.all.within_2sigma.unwrap() - 2.0 / 3.0).abs() < 1e-12);
        assert_eq!(m.occluded.within_2sigma, None);
        assert_eq!(point_metrics(&r[3..]).unwrap().all.within_2sigma, None);
    }
}
