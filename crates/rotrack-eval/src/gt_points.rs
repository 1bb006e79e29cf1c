//! Pairing tracked 3D points with the ground truth of a simulated RGB-D sequence: each track that
//! carries a point is paired with the gt box it overlaps most (IoU >= [`PAIR_IOU`]) on its frame,
//! giving the [`PointRecord`]s that [`point_metrics`](crate::point_metrics) scores. The truth comes
//! from `gt/gt.txt`, `gt/points.csv` (row by row, the same targets) and the instance maps
//! `gt/instances/<frame>.png`, which say whether a target's true point is hidden behind another
//! surface.

use std::collections::btree_map::Entry;
use std::collections::BTreeMap;
use std::path::Path;

use rotrack_core::{BBox, DepthImage, IouConvention, PointSource, TrackOutput};

use crate::error::Result;
use crate::points::PointRecord;

/// The least IoU at which a track is paired with a gt box.
pub const PAIR_IOU: f64 = 0.5;

/// One ground-truth target on one frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GtTarget {
    /// Its box (`gt/gt.txt`).
    pub bbox: BBox,
    /// Its camera-frame target point in metres (`gt/points.csv`).
    pub xyz: [f64; 3],
    /// Whether another surface is at the point's pixel in `gt/instances` (the point is hidden).
    pub hidden: bool,
    /// The target's id (`gt/gt.txt`).
    pub id: u64,
}

/// The ground-truth targets of a sequence, by frame.
pub type GtTargets = BTreeMap<u32, Vec<GtTarget>>;

/// Reads the targets of the sequence folder `seq_dir` from `gt/gt.txt`, `gt/points.csv` and the
/// instance maps `gt/instances/<frame>.png` (a point counts as visible when its frame's map is
/// missing; an unreadable map is an error naming the file).
pub fn read_gt_targets(seq_dir: &Path) -> Result<GtTargets> {
    let points = rotrack_rgbd::read_points(&seq_dir.join("gt/points.csv"))?;
    let rows = rotrack_mot::rows::read_rows(&seq_dir.join("gt/gt.txt"))?;
    let mut instances: BTreeMap<u32, Option<DepthImage>> = BTreeMap::new();
    let mut out = GtTargets::new();
    for (p, r) in points.iter().zip(&rows) {
        let map = match instances.entry(p.frame) {
            Entry::Occupied(e) => e.into_mut(),
            Entry::Vacant(e) => {
                let path = seq_dir.join(format!("gt/instances/{:06}.png", p.frame));
                let map = if path.is_file() {
                    Some(rotrack_mot::images::load_depth(&path, 1.0)?)
                } else {
                    None
                };
                e.insert(map)
            }
        };
        let hidden = map.as_ref().is_some_and(|m| {
            let u = p.uv.0.round().clamp(0.0, (m.width - 1) as f64) as usize;
            let v = p.uv.1.round().clamp(0.0, (m.height - 1) as f64) as usize;
            m.data[v * m.width as usize + u] as u64 != p.id
        });
        out.entry(p.frame).or_default().push(GtTarget {
            bbox: r.bbox,
            xyz: p.xyz,
            hidden,
            id: p.id,
        });
    }
    Ok(out)
}

/// One record per track row that carries a point and overlaps a gt box of its frame by at least
/// [`PAIR_IOU`] (the box it overlaps most; continuous IoU), in track order: the track's point as
/// the estimate (missing, i.e. NaN, when the point has no depth), the target's as the truth,
/// `occluded` when the true point is hidden, and the point's source.
pub fn pair_points(tracks: &[TrackOutput], gt: &GtTargets) -> Vec<PointRecord> {
    let mut records = Vec::new();
    for t in tracks {
        let Some(p) = t.point else { continue };
        let Some(targets) = gt.get(&t.frame) else {
            continue;
        };
        let best = targets
            .iter()
            .map(|g| (g.bbox.iou(&t.bbox, IouConvention::Continuous), g))
            .filter(|(iou, _)| *iou >= PAIR_IOU)
            .max_by(|a, b| a.0.total_cmp(&b.0));
        if let Some((_, g)) = best {
            records.push(PointRecord {
                frame: t.frame,
                id: t.id,
                // A point without depth has no position (the file writes zeros): missing.
                estimate: if p.source == PointSource::NoDepth || p.depth_m <= 0.0 {
                    [f64::NAN; 3]
                } else {
                    p.xyz
                },
                truth: g.xyz,
                occluded: g.hidden,
                source: Some(p.source),
                truth_id: g.id,
                sigma_m: p.sigma_m,
            });
        }
    }
    records
}

#[cfg(test)]
mod tests {
    use super::*;
    use rotrack_core::TargetPoint;

    fn track(frame: u32, id: u64, bbox: BBox, xyz: Option<[f64; 3]>) -> TrackOutput {
        TrackOutput {
            frame,
            id,
            bbox,
            score: 0.9,
            class_id: 0,
            det_index: None,
            point: xyz.map(|xyz| TargetPoint {
                pixel: (0.0, 0.0),
                depth_m: xyz[2],
                xyz,
                source: PointSource::Center,
                sigma_m: 0.0,
            }),
        }
    }

    #[test]
    fn tracks_pair_with_the_box_they_overlap_most() {
        let a = BBox::from_tlwh(100.0, 100.0, 50.0, 100.0);
        let b = BBox::from_tlwh(120.0, 100.0, 50.0, 100.0);
        let far = BBox::from_tlwh(400.0, 100.0, 50.0, 100.0);
        let gt: GtTargets = BTreeMap::from([(
            1,
            vec![
                GtTarget {
                    bbox: a,
                    xyz: [1.0, 0.0, 3.0],
                    hidden: false,
                    id: 1,
                },
                GtTarget {
                    bbox: b,
                    xyz: [2.0, 0.0, 3.0],
                    hidden: true,
                    id: 2,
                },
            ],
        )]);
        let near_b = BBox::from_tlwh(118.0, 100.0, 50.0, 100.0);
        let tracks = [
            track(1, 7, near_b, Some([2.1, 0.0, 3.0])),
            // No point: no record.
            track(1, 8, a, None),
            // Overlaps nothing: no record.
            track(1, 9, far, Some([0.0, 0.0, 1.0])),
            // A frame without truth: no record.
            track(2, 7, near_b, Some([2.1, 0.0, 3.0])),
            track(1, 10, a, Some([1.0, 0.5, 3.0])),
        ];
        let r = pair_points(&tracks, &gt);
        assert_eq!(r.len(), 2, "{r:?}");
        assert_eq!(
            (r[0].id, r[0].truth, r[0].occluded),
            (7, [2.0, 0.0, 3.0], true)
        );
        assert_eq!(r[0].estimate, [2.1, 0.0, 3.0]);
        assert_eq!(
            (r[1].id, r[1].truth, r[1].occluded),
            (10, [1.0, 0.0, 3.0], false)
        );
    }

    #[test]
    fn a_sequence_without_truth_is_an_error_naming_the_file() {
        let dir =
            std::env::temp_dir().join(format!("rotrack-eval-gt-points-{}", std::process::id()));
        let e = read_gt_targets(&dir).unwrap_err().to_string();
        assert!(e.contains("points.csv"), "{e}");
    }
}
