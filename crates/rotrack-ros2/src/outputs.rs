//! The node's messages: tracks as `vision_msgs/Detection2DArray`, located targets as
//! `vision_msgs/Detection3DArray` and `visualization_msgs/MarkerArray` (spheres and id labels for
//! RViz and Foxglove), all stamped with the input image's header.

use rotrack_core::{Detection, Intrinsics, TrackOutput};
use rotrack_ros::msgs::{
    BoundingBox2D, BoundingBox3D, Detection2D, Detection2DArray, Detection3D, Detection3DArray,
    Header, Marker, MarkerArray, ObjectHypothesisWithPose, Pose, PoseWithCovariance,
};

/// How long a marker stays when no newer one replaces it.
pub const MARKER_LIFETIME_NS: i64 = 500_000_000;
/// Sphere diameter, metres.
pub const SPHERE_M: f64 = 0.15;

/// The lateral 1σ of a point, as an angle about the camera (radians): a few pixels of box jitter
/// at a focal length of several hundred pixels. The depth's σ is the point's own `sigma_m`.
pub const LATERAL_SIGMA_RAD: f64 = 0.005;

/// The variance stated for the rotations, which a point does not have (rad²: unknown).
pub const UNKNOWN_ROTATION_VARIANCE: f64 = 1e6;

/// The 6x6 row-major covariance of a point at `xyz` with depth σ `sigma_m`: `σ²` along the camera
/// ray through the point, `(|xyz| · LATERAL_SIGMA_RAD)²` across it, and
/// [`UNKNOWN_ROTATION_VARIANCE`] on the rotations. All zeros for a point without a position.
pub fn point_covariance(xyz: [f64; 3], sigma_m: f64) -> [f64; 36] {
    let mut c = [0.0; 36];
    let r = (xyz[0] * xyz[0] + xyz[1] * xyz[1] + xyz[2] * xyz[2]).sqrt();
    if !(r.is_finite() && r > 0.0 && sigma_m.is_finite() && sigma_m >= 0.0) {
        return c;
    }
    let d = [xyz[0] / r, xyz[1] / r, xyz[2] / r];
    let along = sigma_m * sigma_m;
    let across = (r * LATERAL_SIGMA_RAD).powi(2);
    for i in 0..3 {
        for j in 0..3 {
            let eye = if i == j { 1.0 } else { 0.0 };
            c[i * 6 + j] = along * d[i] * d[j] + across * (eye - d[i] * d[j]);
        }
        c[(i + 3) * 6 + i + 3] = UNKNOWN_ROTATION_VARIANCE;
    }
    c
}

fn hypothesis(t: &TrackOutput) -> ObjectHypothesisWithPose {
    let (position, covariance) = t.point.map_or(([f64::NAN; 3], [0.0; 36]), |p| {
        (p.xyz, point_covariance(p.xyz, p.sigma_m))
    });
    ObjectHypothesisWithPose {
        class_id: t.class_id.to_string(),
        score: t.score,
        pose: PoseWithCovariance {
            pose: Pose {
                position,
                orientation: [0.0, 0.0, 0.0, 1.0],
            },
            covariance,
        },
    }
}

/// The tracks of a frame: one `Detection2D` per track, `id` the track id, the box centre and
/// size in pixels, `results[0]` the class and score with the 3D point (NaN when unknown) and its
/// covariance ([`point_covariance`]).
pub fn tracks_message(header: &Header, tracks: &[TrackOutput]) -> Detection2DArray {
    Detection2DArray {
        header: header.clone(),
        detections: tracks
            .iter()
            .map(|t| {
                let b = &t.bbox;
                Detection2D {
                    header: header.clone(),
                    results: vec![hypothesis(t)],
                    bbox: BoundingBox2D {
                        center: [(b.x1 + b.x2) / 2.0, (b.y1 + b.y2) / 2.0],
                        theta: 0.0,
                        size_x: b.x2 - b.x1,
                        size_y: b.y2 - b.y1,
                    },
                    id: t.id.to_string(),
                }
            })
            .collect(),
    }
}

/// The located targets: one `Detection3D` per track with a known point, centred on it, sized from
/// the box at the point's depth (width and height through the intrinsics, depth as the width).
pub fn points_message(
    header: &Header,
    tracks: &[TrackOutput],
    k: Option<Intrinsics>,
) -> Detection3DArray {
    Detection3DArray {
        header: header.clone(),
        detections: tracks
            .iter()
            .filter_map(|t| {
                let p = t.point?;
                if !p.xyz.iter().all(|v| v.is_finite()) || p.xyz[2] <= 0.0 {
                    return None;
                }
                let z = p.xyz[2];
                let (w, h) = match k {
                    Some(k) => (
                        (t.bbox.x2 - t.bbox.x1) * z / k.fx,
                        (t.bbox.y2 - t.bbox.y1) * z / k.fy,
                    ),
                    None => (0.0, 0.0),
                };
                Some(Detection3D {
                    header: header.clone(),
                    results: vec![hypothesis(t)],
                    bbox: BoundingBox3D {
                        center: Pose {
                            position: p.xyz,
                            orientation: [0.0, 0.0, 0.0, 1.0],
                        },
                        size: [w, h, w],
                    },
                    id: t.id.to_string(),
                })
            })
            .collect(),
    }
}

/// A colour per id (the same hues `rotrack draw` cycles through are not needed here; a golden-angle
/// walk keeps neighbours apart).
fn id_color(id: u64) -> [f32; 4] {
    let h = (id as f64 * 0.618_033_988_75).fract() * 6.0;
    let x = (1.0 - ((h % 2.0) - 1.0).abs()) as f32;
    let (r, g, b) = match h as u32 {
        0 => (1.0, x, 0.0),
        1 => (x, 1.0, 0.0),
        2 => (0.0, 1.0, x),
        3 => (0.0, x, 1.0),
        4 => (x, 0.0, 1.0),
        _ => (1.0, 0.0, x),
    };
    [r, g, b, 0.9]
}

/// Markers for RViz and Foxglove: a DELETEALL first (ids of lost tracks disappear), then per
/// located target a sphere at its point and its id as text above it.
pub fn markers_message(header: &Header, tracks: &[TrackOutput]) -> MarkerArray {
    let mut markers = vec![Marker {
        header: header.clone(),
        ns: "rotrack".into(),
        action: Marker::DELETEALL,
        ..Default::default()
    }];
    for t in tracks {
        let Some(p) = t.point else { continue };
        if !p.xyz.iter().all(|v| v.is_finite()) || p.xyz[2] <= 0.0 {
            continue;
        }
        let id = (t.id % i32::MAX as u64) as i32;
        let base = Marker {
            header: header.clone(),
            id,
            action: Marker::ADD,
            lifetime_ns: MARKER_LIFETIME_NS,
            color: id_color(t.id),
            ..Default::default()
        };
        markers.push(Marker {
            ns: "rotrack/points".into(),
            kind: Marker::SPHERE,
            pose: Pose {
                position: p.xyz,
                orientation: [0.0, 0.0, 0.0, 1.0],
            },
            scale: [SPHERE_M; 3],
            ..base.clone()
        });
        markers.push(Marker {
            ns: "rotrack/ids".into(),
            kind: Marker::TEXT_VIEW_FACING,
            pose: Pose {
                // Optical frame: y points down, so "above" is -y.
                position: [p.xyz[0], p.xyz[1] - 0.25, p.xyz[2]],
                orientation: [0.0, 0.0, 0.0, 1.0],
            },
            scale: [0.0, 0.0, 0.2],
            color: [1.0, 1.0, 1.0, 1.0],
            text: format!("#{}", t.id),
            ..base
        });
    }
    MarkerArray { markers }
}

/// Detections from another node's `vision_msgs/Detection2DArray`: the box from the centre and size,
/// the score and class from the best hypothesis (`class_id` read as an integer, else 0); refused
/// when a box or score is not finite, or a size is negative.
pub fn detections_of(m: &Detection2DArray) -> Result<Vec<Detection>, String> {
    m.detections
        .iter()
        .enumerate()
        .map(|(i, d)| {
            let b = &d.bbox;
            let [cx, cy] = b.center;
            if ![cx, cy, b.size_x, b.size_y].iter().all(|v| v.is_finite())
                || b.size_x < 0.0
                || b.size_y < 0.0
            {
                return Err(format!(
                    "detection {i}: box centre ({cx}, {cy}) size ({}, {}) is not finite and non-negative",
                    b.size_x, b.size_y
                ));
            }
            let best = d
                .results
                .iter()
                .max_by(|a, b| a.score.total_cmp(&b.score));
            let (score, class_id) = match best {
                Some(h) => (h.score, h.class_id.trim().parse::<u32>().unwrap_or(0)),
                None => (1.0, 0),
            };
            if !score.is_finite() {
                return Err(format!("detection {i}: score {score} is not finite"));
            }
            Ok(Detection {
                bbox: rotrack_core::BBox::from_tlwh(
                    cx - b.size_x / 2.0,
                    cy - b.size_y / 2.0,
                    b.size_x,
                    b.size_y,
                ),
                score,
                class_id,
            })
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use rotrack_core::{BBox, PointSource, TargetPoint};

    fn quad(c: &[f64; 36], v: [f64; 3]) -> f64 {
        (0..3)
            .flat_map(|i| (0..3).map(move |j| (i, j)))
            .map(|(i, j)| v[i] * c[i * 6 + j] * v[j])
            .sum()
    }

    #[test]
    fn the_covariance_is_the_depth_sigma_along_the_ray_and_small_across_it() {
        let xyz = [1.0, -0.5, 4.0];
        let c = point_covariance(xyz, 0.2);
        let r = (1.0f64 + 0.25 + 16.0).sqrt();
        let d = [xyz[0] / r, xyz[1] / r, xyz[2] / r];
        assert!((quad(&c, d) - 0.04).abs() < 1e-12);
        // A direction across the ray: (z, 0, -x) normalised is orthogonal to xyz.
        let n = (16.0f64 + 1.0).sqrt();
        let across = [4.0 / n, 0.0, -1.0 / n];
        assert!((quad(&c, across) - (r * LATERAL_SIGMA_RAD).powi(2)).abs() < 1e-12);
        for i in 0..6 {
            for j in 0..6 {
                assert_eq!(c[i * 6 + j], c[j * 6 + i], "symmetric");
            }
        }
        assert_eq!(c[21], UNKNOWN_ROTATION_VARIANCE);
        assert_eq!(c[3], 0.0);
        // No position, no covariance.
        assert_eq!(point_covariance([f64::NAN; 3], 0.2), [0.0; 36]);
        assert_eq!(point_covariance([0.0; 3], 0.2), [0.0; 36]);
    }

    #[test]
    fn detections_carry_the_points_covariance() {
        let point = TargetPoint {
            pixel: (10.0, 20.0),
            depth_m: 3.0,
            xyz: [0.0, 0.0, 3.0],
            source: PointSource::Predicted,
            sigma_m: 0.3,
        };
        let t = TrackOutput {
            frame: 1,
            id: 4,
            bbox: BBox::new(0.0, 0.0, 20.0, 40.0),
            score: 0.9,
            class_id: 0,
            det_index: None,
            point: Some(point),
        };
        let m = tracks_message(&Header::default(), &[t]);
        let cov = m.detections[0].results[0].pose.covariance;
        // On the optical axis the ray is z: the z variance is σ², x and y the lateral one.
        assert!((cov[14] - 0.09).abs() < 1e-12);
        assert!((cov[0] - (3.0 * LATERAL_SIGMA_RAD).powi(2)).abs() < 1e-12);
        let k = Intrinsics {
            fx: 500.0,
            fy: 500.0,
            cx: 10.0,
            cy: 20.0,
        };
        let m = points_message(&Header::default(), &[t], Some(k));
        assert_eq!(m.detections[0].results[0].pose.covariance, cov);
    }
}
