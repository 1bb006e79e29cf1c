use super::*;
use rotrack_testkit::Lcg as Rng;

fn intr(fx: f64, fy: f64, cx: f64, cy: f64) -> Intrinsics {
    Intrinsics { fx, fy, cx, cy }
}

fn cam(k: Intrinsics, distortion: Distortion, width: u32, height: u32) -> CameraModel {
    CameraModel {
        intrinsics: k,
        distortion,
        width,
        height,
    }
}

/// Rotation by `angle` radians about `axis` (Rodrigues).
fn axis_angle(axis: [f64; 3], angle: f64) -> [[f64; 3]; 3] {
    let n = (axis[0] * axis[0] + axis[1] * axis[1] + axis[2] * axis[2]).sqrt();
    let [x, y, z] = [axis[0] / n, axis[1] / n, axis[2] / n];
    let (s, c) = angle.sin_cos();
    let k = 1.0 - c;
    [
        [c + x * x * k, x * y * k - z * s, x * z * k + y * s],
        [y * x * k + z * s, c + y * y * k, y * z * k - x * s],
        [z * x * k - y * s, z * y * k + x * s, c + z * z * k],
    ]
}

#[test]
fn identity_maps_every_pixel_onto_itself() {
    let k = intr(385.3, 384.7, 321.2, 238.9);
    // 100 columns: one full chunk of the row passes and a remainder.
    let m = cam(k, Distortion::None, 100, 37);
    let a = DepthAligner::new(m, m, Pose::IDENTITY).unwrap();
    let mut rng = Rng(7);
    let data: Vec<u16> = (0..100 * 37)
        .map(|_| {
            if rng.below(4) == 0 {
                0
            } else {
                rng.below(65535) as u16 + 1
            }
        })
        .collect();
    let img = DepthImage {
        width: 100,
        height: 37,
        data,
        scale_m: 0.001,
    };
    let out = a.align(&img).unwrap();
    assert_eq!(out, img);

    // The same with a (shared) distorted lens and a full-size image.
    let d = Distortion::PlumbBob {
        k1: -0.05,
        k2: 0.02,
        p1: 0.001,
        p2: -0.0005,
        k3: 0.0,
    };
    let m = cam(k, d, 640, 480);
    let a = DepthAligner::new(m, m, Pose::IDENTITY).unwrap();
    let data: Vec<u16> = (0..640 * 480)
        .map(|_| {
            if rng.below(5) == 0 {
                0
            } else {
                rng.below(65535) as u16 + 1
            }
        })
        .collect();
    let img = DepthImage {
        width: 640,
        height: 480,
        data,
        scale_m: 0.0001,
    };
    assert_eq!(a.align(&img).unwrap(), img);
}

// ---- the analytic scene: a plane at z = 2 m and a box at 1 m, in the depth camera's frame ----

const PLANE_Z: f64 = 2.0;
const BOX_MIN: [f64; 3] = [-0.25, -0.1, 1.0];
const BOX_MAX: [f64; 3] = [0.15, 0.2, 1.4];
const PLANE: u8 = 0;
const BOX: u8 = 1;
/// A plane point the depth camera cannot see (behind the box from its viewpoint).
const HIDDEN: u8 = 2;
const MISS: u8 = 3;

/// The first hit along `o + λ d`, `λ > 0`: `(λ, PLANE | BOX)`.
fn cast(o: [f64; 3], d: [f64; 3]) -> Option<(f64, u8)> {
    let mut best: Option<(f64, u8)> = None;
    if d[2] > 0.0 {
        let l = (PLANE_Z - o[2]) / d[2];
        if l > 0.0 {
            best = Some((l, PLANE));
        }
    }
    let (mut t0, mut t1) = (f64::NEG_INFINITY, f64::INFINITY);
    for a in 0..3 {
        if d[a].abs() < 1e-15 {
            if o[a] < BOX_MIN[a] || o[a] > BOX_MAX[a] {
                return best;
            }
        } else {
            let (p, q) = ((BOX_MIN[a] - o[a]) / d[a], (BOX_MAX[a] - o[a]) / d[a]);
            t0 = t0.max(p.min(q));
            t1 = t1.min(p.max(q));
        }
    }
    if t0 <= t1 && t0 > 0.0 && best.is_none_or(|(l, _)| t0 < l) {
        best = Some((t0, BOX));
    }
    best
}

/// A camera placed by `pose` (scene frame to camera frame) looking into the scene.
struct View {
    model: CameraModel,
    /// Camera centre in the scene frame.
    centre: [f64; 3],
    /// `Rᵀ`, camera directions to scene directions.
    rt: [[f64; 3]; 3],
}

impl View {
    fn new(model: CameraModel, pose: &Pose) -> View {
        let r = pose.rotation;
        let rt = [
            [r[0][0], r[1][0], r[2][0]],
            [r[0][1], r[1][1], r[2][1]],
            [r[0][2], r[1][2], r[2][2]],
        ];
        let t = pose.translation;
        let centre = [
            -(rt[0][0] * t[0] + rt[0][1] * t[1] + rt[0][2] * t[2]),
            -(rt[1][0] * t[0] + rt[1][1] * t[1] + rt[1][2] * t[2]),
            -(rt[2][0] * t[0] + rt[2][1] * t[1] + rt[2][2] * t[2]),
        ];
        View { model, centre, rt }
    }

    /// The hit through pixel `(u, v)`: camera-frame depth, label, scene point.
    fn hit(&self, u: f64, v: f64) -> Option<(f64, u8, [f64; 3])> {
        let (x, y) = pixel_ray(&self.model, u, v)?;
        let rt = &self.rt;
        let d = [
            rt[0][0] * x + rt[0][1] * y + rt[0][2],
            rt[1][0] * x + rt[1][1] * y + rt[1][2],
            rt[2][0] * x + rt[2][1] * y + rt[2][2],
        ];
        let (l, label) = cast(self.centre, d)?;
        let c = self.centre;
        Some((
            l,
            label,
            [c[0] + l * d[0], c[1] + l * d[1], c[2] + l * d[2]],
        ))
    }
}

/// Renders the depth camera (the scene frame itself) in millimetres.
fn render_depth(model: CameraModel) -> DepthImage {
    let view = View::new(model, &Pose::IDENTITY);
    let mut data = Vec::with_capacity((model.width * model.height) as usize);
    for v in 0..model.height {
        for u in 0..model.width {
            data.push(match view.hit(u as f64, v as f64) {
                Some((l, _, _)) => (l * 1000.0).round() as u16,
                None => 0,
            });
        }
    }
    DepthImage {
        width: model.width,
        height: model.height,
        data,
        scale_m: 0.001,
    }
}

/// Renders the colour camera: millimetres and a label per pixel, where a plane point the depth
/// camera cannot see is `HIDDEN`.
fn render_color(model: CameraModel, pose: &Pose, depth: CameraModel) -> (Vec<u16>, Vec<u8>) {
    let view = View::new(model, pose);
    let dview = View::new(depth, &Pose::IDENTITY);
    let dk = depth.intrinsics;
    let mut mm = Vec::new();
    let mut labels = Vec::new();
    for v in 0..model.height {
        for u in 0..model.width {
            let Some((l, label, p)) = view.hit(u as f64, v as f64) else {
                mm.push(0);
                labels.push(MISS);
                continue;
            };
            mm.push((l * 1000.0).round() as u16);
            // Visible from the depth camera: inside its image and first along its ray.
            let (xd, yd) = depth.distortion.distort(p[0] / p[2], p[1] / p[2]);
            let (pu, pv) = (dk.fx * xd + dk.cx, dk.fy * yd + dk.cy);
            let inside = pu >= -0.5
                && pv >= -0.5
                && pu <= depth.width as f64 - 0.5
                && pv <= depth.height as f64 - 0.5;
            let seen = inside
                && dview
                    .hit(pu, pv)
                    .is_some_and(|(ld, _, _)| (ld - p[2]).abs() < 1e-6);
            labels.push(if seen { label } else { HIDDEN });
        }
    }
    (mm, labels)
}

/// Aligns the rendered depth image and compares with the colour rendering; returns the fraction
/// of colour pixels checked.
fn check_scene(depth: CameraModel, color: CameraModel, pose: Pose) -> f64 {
    let a = DepthAligner::new(depth, color, pose).unwrap();
    let img = render_depth(depth);
    let out = a.align(&img).unwrap();
    assert_eq!((out.width, out.height), (color.width, color.height));
    assert_eq!(out.scale_m, 0.001);
    let (want, labels) = render_color(color, &pose, depth);
    let (w, h) = (color.width as i64, color.height as i64);
    let (mut checked, mut boxes, mut hidden) = (0usize, 0usize, 0usize);
    for y in 0..h {
        for x in 0..w {
            let i = (y * w + x) as usize;
            let label = labels[i];
            // Within 2 px (Chebyshev) of a change of label: box silhouette or shadow boundary.
            let near_edge = (-2..=2).any(|dy: i64| {
                (-2..=2).any(|dx: i64| {
                    let (xx, yy) = (x + dx, y + dy);
                    xx >= 0
                        && yy >= 0
                        && xx < w
                        && yy < h
                        && labels[(yy * w + xx) as usize] != label
                })
            });
            if near_edge {
                continue;
            }
            checked += 1;
            match label {
                PLANE | BOX => {
                    let d = (out.data[i] as i32 - want[i] as i32).abs();
                    assert!(
                        d <= 1,
                        "colour pixel ({x}, {y}) label {label}: aligned {} rendered {}",
                        out.data[i],
                        want[i]
                    );
                    boxes += (label == BOX) as usize;
                }
                _ => {
                    assert_eq!(out.data[i], 0, "colour pixel ({x}, {y}) label {label}");
                    hidden += (label == HIDDEN) as usize;
                }
            }
        }
    }
    // The scene is not degenerate: the box and its depth shadow are both in view.
    assert!(boxes > 10_000, "{boxes} box pixels");
    assert!(hidden > 500, "{hidden} hidden pixels");
    let fraction = checked as f64 / (w * h) as f64;
    eprintln!(
        "checked {checked} of {} colour pixels ({:.1} %): {boxes} box, {hidden} hidden",
        w * h,
        100.0 * fraction
    );
    fraction
}

fn scene_cameras() -> (CameraModel, CameraModel, Pose) {
    let depth = cam(intr(385.2, 384.9, 321.3, 238.6), Distortion::None, 640, 480);
    let color = cam(intr(760.0, 759.3, 401.2, 297.5), Distortion::None, 800, 600);
    let pose = Pose {
        rotation: axis_angle([0.2, 1.0, 0.3], 1f64.to_radians()),
        translation: [0.025, 0.0004, -0.0003],
    };
    (depth, color, pose)
}

/// Tolerance: 1 raw unit (1 mm) on every colour pixel more than 2 px from a box silhouette or a
/// shadow boundary; the plane pixels the depth camera cannot see must be 0.
#[test]
fn plane_and_box_match_the_colour_rendering() {
    let (depth, color, pose) = scene_cameras();
    let fraction = check_scene(depth, color, pose);
    assert!(fraction > 0.95, "{fraction}");
}

#[test]
fn distorted_colour_matches_the_distorted_rendering() {
    let (depth, mut color, pose) = scene_cameras();
    color.distortion = Distortion::PlumbBob {
        k1: -0.06,
        k2: 0.03,
        p1: 0.0012,
        p2: -0.0008,
        k3: 0.0,
    };
    let fraction = check_scene(depth, color, pose);
    assert!(fraction > 0.95, "{fraction}");
}

#[test]
fn distorted_depth_and_colour_match_the_rendering() {
    let (mut depth, mut color, pose) = scene_cameras();
    depth.distortion = Distortion::Equidistant {
        k1: -0.01,
        k2: 0.02,
        k3: -0.01,
        k4: 0.002,
    };
    color.distortion = Distortion::PlumbBob {
        k1: 0.04,
        k2: -0.02,
        p1: -0.0005,
        p2: 0.001,
        k3: 0.0,
    };
    let fraction = check_scene(depth, color, pose);
    assert!(fraction > 0.95, "{fraction}");
}

/// Two depth pixels, 1 m and 2 m away, whose parallax puts them on the same colour pixel, in both
/// scan orders (near first, far first): the near one wins.
#[test]
fn nearest_depth_wins() {
    // f = 500, baseline 20 mm: a pixel at 1 m moves 10 px, one at 2 m moves 5 px.
    let m = cam(intr(500.0, 500.0, 20.0, 0.0), Distortion::None, 40, 1);
    for (b, near_u, far_u, target) in [(0.02, 5, 10, 15), (-0.02, 30, 25, 20)] {
        let pose = Pose {
            rotation: Pose::IDENTITY.rotation,
            translation: [b, 0.0, 0.0],
        };
        let a = DepthAligner::new(m, m, pose).unwrap();
        let mut data = vec![0u16; 40];
        data[near_u] = 1000;
        data[far_u] = 2000;
        let img = DepthImage {
            width: 40,
            height: 1,
            data,
            scale_m: 0.001,
        };
        let out = a.align(&img).unwrap();
        assert_eq!(out.data[target], 1000, "baseline {b}: {:?}", out.data);
        assert_eq!(out.data.iter().filter(|&&z| z == 1000).count(), 1);
        assert_eq!(out.data.iter().filter(|&&z| z == 2000).count(), 0);
    }
}

#[test]
fn bad_inputs_are_errors_naming_the_problem() {
    let k = intr(400.0, 400.0, 32.0, 24.0);
    let m = cam(k, Distortion::None, 64, 48);
    let err = |d: CameraModel, c: CameraModel, p: Pose| {
        DepthAligner::new(d, c, p).unwrap_err().to_string()
    };
    let mut p = Pose::IDENTITY;
    p.rotation[0][1] = 0.1;
    let e = err(m, m, p);
    assert!(e.contains("not orthonormal"), "{e}");
    let mut p = Pose::IDENTITY;
    p.rotation[2][2] = -1.0;
    let e = err(m, m, p);
    assert!(
        e.contains("determinant -1") && e.contains("reflection"),
        "{e}"
    );
    let mut p = Pose::IDENTITY;
    p.rotation[1][0] = f64::INFINITY;
    let e = err(m, m, p);
    assert!(e.contains("R[1][0]") && e.contains("not finite"), "{e}");
    let mut p = Pose::IDENTITY;
    p.translation[1] = f64::NAN;
    let e = err(m, m, p);
    assert!(e.contains("translation y = NaN"), "{e}");
    // A rotation off by 1e-7 (float calibration files) is fine, 1e-5 is not.
    let mut p = Pose::IDENTITY;
    p.rotation[0][0] = 1.0 + 1e-7;
    assert!(DepthAligner::new(m, m, p).is_ok());
    p.rotation[0][0] = 1.0 + 1e-5;
    assert!(err(m, m, p).contains("not orthonormal"));

    let mut z = m;
    z.width = 0;
    let e = err(z, m, Pose::IDENTITY);
    assert!(e.contains("depth camera size 0x48"), "{e}");
    let mut z = m;
    z.height = 0;
    let e = err(m, z, Pose::IDENTITY);
    assert!(e.contains("colour camera size 64x0"), "{e}");
    let mut z = m;
    z.width = MAX_SIDE + 1;
    assert!(err(m, z, Pose::IDENTITY).contains("colour camera size"));
    let mut z = m;
    z.intrinsics.fx = 0.0;
    let e = err(z, m, Pose::IDENTITY);
    assert!(e.contains("depth camera intrinsic fx = 0"), "{e}");
    let mut z = m;
    z.intrinsics.fy = -3.0;
    assert!(err(m, z, Pose::IDENTITY).contains("colour camera intrinsic fy = -3"));
    let mut z = m;
    z.intrinsics.cy = f64::NAN;
    assert!(err(m, z, Pose::IDENTITY).contains("intrinsic cy = NaN"));
    let mut z = m;
    z.distortion = Distortion::PlumbBob {
        k1: f64::NAN,
        k2: 0.0,
        p1: 0.0,
        p2: 0.0,
        k3: 0.0,
    };
    assert!(err(z, m, Pose::IDENTITY).contains("depth camera distortion"));

    let a = DepthAligner::new(m, m, Pose::IDENTITY).unwrap();
    let img = DepthImage {
        width: 32,
        height: 48,
        data: vec![1000; 32 * 48],
        scale_m: 0.001,
    };
    let e = a.align(&img).unwrap_err().to_string();
    assert!(
        e.contains("32x48") && e.contains("64x48") && e.contains("depth camera model"),
        "{e}"
    );
    let img = DepthImage {
        width: 64,
        height: 48,
        data: vec![1000; 10],
        scale_m: 0.001,
    };
    assert!(a
        .align(&img)
        .unwrap_err()
        .to_string()
        .contains("holds 10 values"));
    for scale_m in [0.0, -0.001, f64::NAN, f64::INFINITY] {
        let img = DepthImage {
            width: 64,
            height: 48,
            data: vec![1000; 64 * 48],
            scale_m,
        };
        assert!(a.align(&img).unwrap_err().to_string().contains("scale_m"));
    }
}

fn random_camera(rng: &mut Rng) -> CameraModel {
    let width = 1 + rng.below(16) as u32;
    let height = 1 + rng.below(16) as u32;
    let f = rng.range(2.0, 40.0);
    let k = intr(
        f,
        f * rng.range(0.8, 1.25),
        rng.range(-2.0, width as f64 + 2.0),
        rng.range(-2.0, height as f64 + 2.0),
    );
    let distortion = match rng.below(5) {
        0 => Distortion::PlumbBob {
            k1: rng.range(-0.3, 0.3),
            k2: rng.range(-0.1, 0.1),
            p1: rng.range(-0.01, 0.01),
            p2: rng.range(-0.01, 0.01),
            k3: rng.range(-0.01, 0.01),
        },
        1 => Distortion::Equidistant {
            k1: rng.range(-0.05, 0.05),
            k2: rng.range(-0.05, 0.05),
            k3: rng.range(-0.02, 0.02),
            k4: rng.range(-0.01, 0.01),
        },
        _ => Distortion::None,
    };
    cam(k, distortion, width, height)
}

/// ~500 random images, cameras and poses: no panic, the colour camera's size, and every output
/// value is 0 or the colour-frame depth of some valid input pixel (within 1 raw unit for `f32`
/// rounding); for z-preserving poses (rotation about the optical axis, no z translation) every
/// output value is exactly some input value.
#[test]
fn random_inputs_give_input_values_or_zero() {
    let mut rng = Rng(0x5EED);
    let (mut landed, mut cases_landed) = (0usize, 0usize);
    for case in 0..500 {
        let depth = random_camera(&mut rng);
        let color = random_camera(&mut rng);
        let z_preserving = case % 2 == 0;
        let pose = if z_preserving {
            let (s, c) = rng.range(-3.2, 3.2).sin_cos();
            Pose {
                rotation: [[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]],
                translation: [rng.range(-0.1, 0.1), rng.range(-0.1, 0.1), 0.0],
            }
        } else {
            let axis = [
                rng.range(-1.0, 1.0),
                rng.range(-1.0, 1.0),
                rng.range(-1.0, 1.0) + 1e-3,
            ];
            let angle = if rng.below(2) == 0 {
                rng.range(-0.05, 0.05)
            } else {
                rng.range(-3.2, 3.2)
            };
            Pose {
                rotation: axis_angle(axis, angle),
                translation: [
                    rng.range(-0.3, 0.3),
                    rng.range(-0.3, 0.3),
                    rng.range(-0.3, 0.3),
                ],
            }
        };
        let a =
            DepthAligner::new(depth, color, pose).unwrap_or_else(|e| panic!("case {case}: {e}"));
        let zero_p = rng.below(4);
        let narrow = rng.below(2) == 0;
        let data: Vec<u16> = (0..depth.width * depth.height)
            .map(|_| {
                if rng.below(4) < zero_p {
                    0
                } else if narrow {
                    300 + rng.below(3000) as u16
                } else {
                    1 + rng.below(65535) as u16
                }
            })
            .collect();
        let scale_m = [0.001, 0.0001, rng.range(0.0002, 0.005)][rng.below(3)];
        let img = DepthImage {
            width: depth.width,
            height: depth.height,
            data,
            scale_m,
        };
        let out = a.align(&img).unwrap();
        assert_eq!((out.width, out.height), (color.width, color.height));
        assert_eq!(out.data.len(), (color.width * color.height) as usize);
        assert_eq!(out.scale_m, scale_m);

        // The colour-frame depth of every valid input pixel, in raw units.
        let mut candidates: Vec<f64> = Vec::new();
        for v in 0..depth.height {
            for u in 0..depth.width {
                let raw = img.data[(v * depth.width + u) as usize];
                if raw == 0 {
                    continue;
                }
                if let Some((x, y)) = pixel_ray(&depth, u as f64, v as f64) {
                    let z = raw as f64 * scale_m;
                    candidates.push(pose.transform([x * z, y * z, z])[2] / scale_m);
                }
            }
        }
        candidates.sort_by(f64::total_cmp);
        cases_landed += out.data.iter().any(|&o| o != 0) as usize;
        for &o in out.data.iter().filter(|&&o| o != 0) {
            landed += 1;
            if z_preserving {
                assert!(
                    img.data.contains(&o),
                    "case {case}: output {o} is no input value"
                );
            } else {
                let i = candidates.partition_point(|&c| c < o as f64 - 1.0);
                assert!(
                    candidates.get(i).is_some_and(|&c| c <= o as f64 + 1.0),
                    "case {case}: output {o} is no colour-frame input depth"
                );
            }
        }
    }
    // Not vacuous: plenty of pixels landed, in many cases.
    eprintln!("{landed} output pixels filled in {cases_landed} of 500 cases");
    assert!(
        landed > 2_000 && cases_landed > 100,
        "{landed} {cases_landed}"
    );
}
