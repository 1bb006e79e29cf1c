//! Depth-to-colour alignment: re-renders a depth image recorded in the depth camera's own frame
//! (RealSense `/camera/depth/image_rect_raw`, its own `CameraInfo`) into the colour camera, so that
//! the tracker gets depth with the colour image's size and intrinsics.
//!
//! # Method
//!
//! This follows the splatting scheme of librealsense's depth-to-colour `align` (learnt from its
//! description, written afresh here):
//!
//! 1. [`DepthAligner::new`] precomputes, once, the undistorted normalised ray of every depth pixel
//!    corner `(u ± 0.5, v ± 0.5)` (through [`Distortion::undistort`]) already rotated into the colour
//!    frame, and for every pixel centre the colour-frame `z` of its unit-depth ray.
//! 2. [`DepthAligner::align`] takes each valid depth pixel at depth `z`, places its top-left corner
//!    `(u - 0.5, v - 0.5)` and bottom-right corner `(u + 0.5, v + 0.5)` at that depth, moves them into
//!    the colour frame (`p_c = R p_d + t`), projects them with the colour intrinsics and
//!    [`Distortion::distort`], and writes the pixel's depth into every colour pixel whose centre lies
//!    in the rectangle the two projected corners span (widened by [`SEAM_MARGIN_PX`] on each side so
//!    that neighbouring depth pixels at slightly different depths leave no cracks between them).
//! 3. Where several depth pixels land on one colour pixel the nearest wins (a z-buffer); colour pixels
//!    nothing lands on are 0.
//!
//! One deliberate difference from librealsense: the value written is the point's depth **in the
//! colour frame** (the `z` of `R p_d + t`, rounded to raw units), not the depth-frame `z` copied
//! unchanged, so that deprojecting the aligned image with the colour intrinsics gives the right 3D
//! point even when the two cameras are not exactly parallel. With a pure x/y baseline and a rotation
//! about the optical axis (the z-preserving case) the two agree exactly and every output value is an
//! input value.
//!
//! The two-corner rectangle is exact for cameras whose relative rotation is small (a rigid RGB-D
//! module); for large relative rotations it is an approximation of the pixel's footprint, as in
//! librealsense. Colour-frame depths that do not fit `1..=65535` raw units are dropped.
//!
//! The work per frame is single-threaded, allocation-free with [`DepthAligner::align_into`], and uses
//! `f32` arithmetic on integer depth.

use rotrack_core::{DepthImage, Intrinsics};

use crate::camera_model::Distortion;

/// Largest width or height either camera may have (guards the precomputed tables' size).
pub const MAX_SIDE: u32 = 16_384;

/// Tolerance on the rotation: every entry of `RᵀR − I` must be within this (no renormalisation is
/// done), and the determinant within this of `+1`.
pub const ROTATION_TOLERANCE: f64 = 1e-6;

/// How far (in colour pixels) each projected depth-pixel rectangle is widened on every side before
/// the colour pixel centres inside it are filled. Closes the hairline cracks that appear between
/// neighbouring depth pixels at slightly different depths; below 0.5, so that identical cameras map
/// every pixel onto itself alone.
pub const SEAM_MARGIN_PX: f32 = 0.25;

/// A camera as the aligner needs it: pinhole intrinsics, lens distortion and image size.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CameraModel {
    /// Pinhole intrinsics in pixels.
    pub intrinsics: Intrinsics,
    /// Lens distortion on normalised coordinates.
    pub distortion: Distortion,
    /// Image width in pixels.
    pub width: u32,
    /// Image height in pixels.
    pub height: u32,
}

/// A rigid transform that maps depth-frame points into the colour frame: `p_c = R p_d + t`, metres.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Pose {
    /// Rotation matrix `R`, row-major.
    pub rotation: [[f64; 3]; 3],
    /// Translation `t` in metres.
    pub translation: [f64; 3],
}

impl Pose {
    /// The identity transform (the two frames coincide).
    pub const IDENTITY: Pose = Pose {
        rotation: [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]],
        translation: [0.0; 3],
    };

    /// Maps a depth-frame point into the colour frame.
    pub fn transform(&self, p: [f64; 3]) -> [f64; 3] {
        let r = &self.rotation;
        let t = &self.translation;
        [
            r[0][0] * p[0] + r[0][1] * p[1] + r[0][2] * p[2] + t[0],
            r[1][0] * p[0] + r[1][1] * p[1] + r[1][2] * p[2] + t[1],
            r[2][0] * p[0] + r[2][1] * p[1] + r[2][2] * p[2] + t[2],
        ]
    }
}

/// What is wrong with an aligner's set-up or input.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum AlignError {
    /// A camera's width or height is zero or above [`MAX_SIDE`].
    #[error("{camera} camera size {width}x{height} is invalid: each side must be 1..={max}", max = MAX_SIDE)]
    BadSize {
        /// `"depth"` or `"colour"`.
        camera: &'static str,
        /// The width given.
        width: u32,
        /// The height given.
        height: u32,
    },
    /// A focal length is not finite and positive, or a principal point coordinate is not finite.
    #[error("{camera} camera intrinsic {field} = {value} is invalid: it must be {requirement}")]
    BadIntrinsics {
        /// `"depth"` or `"colour"`.
        camera: &'static str,
        /// `"fx"`, `"fy"`, `"cx"` or `"cy"`.
        field: &'static str,
        /// The value given.
        value: f64,
        /// What it must be.
        requirement: &'static str,
    },
    /// A distortion coefficient is not finite.
    #[error("{camera} camera distortion has a non-finite coefficient: {distortion:?}")]
    BadDistortion {
        /// `"depth"` or `"colour"`.
        camera: &'static str,
        /// The model given.
        distortion: Distortion,
    },
    /// A rotation entry is NaN or infinite.
    #[error("depth-to-colour rotation entry R[{row}][{col}] = {value} is not finite")]
    NonFiniteRotation {
        /// Row index.
        row: usize,
        /// Column index.
        col: usize,
        /// The value given.
        value: f64,
    },
    /// The rotation's rows are not orthonormal within [`ROTATION_TOLERANCE`].
    #[error(
        "depth-to-colour rotation is not orthonormal: the largest entry of RᵀR − I is {deviation:e} \
         (tolerance {tol:e})", tol = ROTATION_TOLERANCE
    )]
    NotOrthonormal {
        /// The largest absolute entry of `RᵀR − I`.
        deviation: f64,
    },
    /// The matrix is orthonormal but a reflection (determinant −1).
    #[error("depth-to-colour rotation has determinant {det} (a reflection); a rotation has +1")]
    Reflection {
        /// The determinant.
        det: f64,
    },
    /// A translation component is NaN or infinite.
    #[error("depth-to-colour translation {axis} = {value} is not finite")]
    NonFiniteTranslation {
        /// `'x'`, `'y'` or `'z'`.
        axis: char,
        /// The value given.
        value: f64,
    },
    /// The input depth image's size differs from the depth camera model's.
    #[error(
        "input depth image is {got_width}x{got_height} but the depth camera model is {width}x{height}"
    )]
    InputSize {
        /// The input's width.
        got_width: u32,
        /// The input's height.
        got_height: u32,
        /// The model's width.
        width: u32,
        /// The model's height.
        height: u32,
    },
    /// The input's data length does not match its stated size.
    #[error("input depth image holds {len} values but {width}x{height} needs {expected}")]
    InputLength {
        /// Values in `data`.
        len: usize,
        /// Stated width.
        width: u32,
        /// Stated height.
        height: u32,
        /// `width * height`.
        expected: usize,
    },
    /// The input's `scale_m` is not finite and positive.
    #[error("input depth scale_m = {0} is invalid: it must be finite and positive")]
    BadScale(f64),
}

/// Re-renders depth images from a depth camera into a colour camera (see the [module docs](self)).
///
/// Holds the precomputed per-pixel rays; build it once per camera pair and reuse it every frame.
#[derive(Debug, Clone)]
pub struct DepthAligner {
    depth: CameraModel,
    color: CameraModel,
    depth_to_color: Pose,
    /// `R · ray` for every depth pixel corner, one table per component (so the per-row pass
    /// vectorises), each `(width + 1) * (height + 1)` row-major; corner `(i, j)` sits at pixel
    /// coordinates `(i - 0.5, j - 0.5)`. NaN where undistortion failed.
    corners: [Vec<f32>; 3],
    /// The colour-frame `z` of each depth pixel centre's unit-depth ray (`R[2] · ray`), row-major.
    /// NaN where undistortion failed.
    center_z: Vec<f32>,
    /// For a distorted colour camera: `[x_min, x_max, y_min, y_max]` of the undistorted normalised
    /// coordinates worth projecting (the image's border undistorted, widened by 10 %), so that points
    /// far outside the field of view, where the polynomial folds back, land nowhere.
    color_bounds: Option<[f32; 4]>,
}

fn check_camera(camera: &'static str, m: &CameraModel) -> Result<(), AlignError> {
    if m.width == 0 || m.height == 0 || m.width > MAX_SIDE || m.height > MAX_SIDE {
        return Err(AlignError::BadSize {
            camera,
            width: m.width,
            height: m.height,
        });
    }
    let k = &m.intrinsics;
    for (field, value) in [("fx", k.fx), ("fy", k.fy)] {
        if !(value.is_finite() && value > 0.0) {
            return Err(AlignError::BadIntrinsics {
                camera,
                field,
                value,
                requirement: "finite and positive",
            });
        }
    }
    for (field, value) in [("cx", k.cx), ("cy", k.cy)] {
        if !value.is_finite() {
            return Err(AlignError::BadIntrinsics {
                camera,
                field,
                value,
                requirement: "finite",
            });
        }
    }
    let coeffs: &[f64] = match &m.distortion {
        Distortion::None => &[],
        Distortion::PlumbBob { k1, k2, p1, p2, k3 } => &[*k1, *k2, *p1, *p2, *k3],
        Distortion::Equidistant { k1, k2, k3, k4 } => &[*k1, *k2, *k3, *k4],
    };
    if coeffs.iter().any(|c| !c.is_finite()) {
        return Err(AlignError::BadDistortion {
            camera,
            distortion: m.distortion,
        });
    }
    Ok(())
}

fn check_pose(pose: &Pose) -> Result<(), AlignError> {
    let r = &pose.rotation;
    for (row, rr) in r.iter().enumerate() {
        for (col, &value) in rr.iter().enumerate() {
            if !value.is_finite() {
                return Err(AlignError::NonFiniteRotation { row, col, value });
            }
        }
    }
    let mut deviation: f64 = 0.0;
    for i in 0..3 {
        for j in 0..3 {
            let dot: f64 = (0..3).map(|k| r[k][i] * r[k][j]).sum();
            let want = if i == j { 1.0 } else { 0.0 };
            deviation = deviation.max((dot - want).abs());
        }
    }
    if deviation > ROTATION_TOLERANCE {
        return Err(AlignError::NotOrthonormal { deviation });
    }
    let det = r[0][0] * (r[1][1] * r[2][2] - r[1][2] * r[2][1])
        - r[0][1] * (r[1][0] * r[2][2] - r[1][2] * r[2][0])
        + r[0][2] * (r[1][0] * r[2][1] - r[1][1] * r[2][0]);
    if (det - 1.0).abs() > ROTATION_TOLERANCE {
        return Err(AlignError::Reflection { det });
    }
    for (axis, &value) in ['x', 'y', 'z'].iter().zip(&pose.translation) {
        if !value.is_finite() {
            return Err(AlignError::NonFiniteTranslation { axis: *axis, value });
        }
    }
    Ok(())
}

/// Depth pixels per chunk of the per-row passes in [`DepthAligner::align_into`].
const CHUNK: usize = 64;

/// `ceil(x)` clamped to `0..=hi` (`0 <= hi <= MAX_SIDE`), NaN giving 0, without `f32::ceil` (a libm
/// call on baseline x86-64) or a saturating float-to-int cast, so that it vectorises.
#[inline(always)]
fn ceil_clamped(x: f32, hi: f32) -> i32 {
    // 2^23: adding it to a float in 0..2^22 rounds it to the nearest integer, which then sits in the
    // low mantissa bits.
    const MAGIC: f32 = 8_388_608.0;
    // `max` and `min` ignore a NaN operand, so x is a number in 0..=hi here.
    let x = x.max(0.0).min(hi);
    let nearest = ((x + MAGIC).to_bits() - MAGIC.to_bits()) as i32;
    nearest + ((nearest as f32) < x) as i32
}

/// The undistorted normalised coordinates of pixel coordinates `(px, py)`.
fn pixel_ray(m: &CameraModel, px: f64, py: f64) -> Option<(f64, f64)> {
    let k = &m.intrinsics;
    m.distortion
        .undistort((px - k.cx) / k.fx, (py - k.cy) / k.fy)
}

impl DepthAligner {
    /// An aligner from the depth camera, the colour camera, and the transform taking depth-frame
    /// points to the colour frame.
    ///
    /// Errors name what is wrong: a size of 0 or above [`MAX_SIDE`], a focal length that is not finite
    /// and positive, a non-finite principal point or distortion coefficient, a rotation that is not
    /// orthonormal within [`ROTATION_TOLERANCE`] (checked on `RᵀR − I`, without renormalising) or has
    /// determinant −1, or a non-finite rotation entry or translation.
    pub fn new(
        depth: CameraModel,
        color: CameraModel,
        depth_to_color: Pose,
    ) -> Result<Self, AlignError> {
        check_camera("depth", &depth)?;
        check_camera("colour", &color)?;
        check_pose(&depth_to_color)?;

        let r = &depth_to_color.rotation;
        let (dw, dh) = (depth.width as usize, depth.height as usize);
        let mut corners: [Vec<f32>; 3] =
            std::array::from_fn(|_| Vec::with_capacity((dw + 1) * (dh + 1)));
        for j in 0..=dh {
            for i in 0..=dw {
                let ray = pixel_ray(&depth, i as f64 - 0.5, j as f64 - 0.5);
                for (table, r) in corners.iter_mut().zip(r) {
                    table.push(match ray {
                        Some((x, y)) => (r[0] * x + r[1] * y + r[2]) as f32,
                        None => f32::NAN,
                    });
                }
            }
        }
        let mut center_z = Vec::with_capacity(dw * dh);
        for v in 0..dh {
            for u in 0..dw {
                center_z.push(match pixel_ray(&depth, u as f64, v as f64) {
                    Some((x, y)) => (r[2][0] * x + r[2][1] * y + r[2][2]) as f32,
                    None => f32::NAN,
                });
            }
        }

        let color_bounds = (!color.distortion.is_none())
            .then(|| {
                let (w, h) = (color.width as f64, color.height as f64);
                let mut b = [
                    f64::INFINITY,
                    f64::NEG_INFINITY,
                    f64::INFINITY,
                    f64::NEG_INFINITY,
                ];
                let mut take = |px: f64, py: f64| {
                    if let Some((x, y)) = pixel_ray(&color, px, py) {
                        b = [b[0].min(x), b[1].max(x), b[2].min(y), b[3].max(y)];
                    }
                };
                for i in 0..=color.width {
                    take(i as f64 - 0.5, -0.5);
                    take(i as f64 - 0.5, h - 0.5);
                }
                for j in 0..=color.height {
                    take(-0.5, j as f64 - 0.5);
                    take(w - 0.5, j as f64 - 0.5);
                }
                // The principal point's neighbourhood is always worth projecting.
                take(color.intrinsics.cx, color.intrinsics.cy);
                (b[0] <= b[1] && b[2] <= b[3]).then(|| {
                    let (mx, my) = (0.1 * (b[1] - b[0]), 0.1 * (b[3] - b[2]));
                    [
                        (b[0] - mx) as f32,
                        (b[1] + mx) as f32,
                        (b[2] - my) as f32,
                        (b[3] + my) as f32,
                    ]
                })
            })
            .flatten();

        Ok(DepthAligner {
            depth,
            color,
            depth_to_color,
            corners,
            center_z,
            color_bounds,
        })
    }

    /// The depth camera the input comes from.
    pub fn depth_model(&self) -> &CameraModel {
        &self.depth
    }

    /// The colour camera the output is rendered into.
    pub fn color_model(&self) -> &CameraModel {
        &self.color
    }

    /// The depth-to-colour transform.
    pub fn depth_to_color(&self) -> &Pose {
        &self.depth_to_color
    }

    /// Depth aligned to the colour camera: the colour image's size, raw units with the input's
    /// `scale_m`, 0 where no depth pixel lands.
    ///
    /// Errors when the input's size differs from the depth camera model's, its data length does not
    /// match its size, or its `scale_m` is not finite and positive.
    pub fn align(&self, depth: &DepthImage) -> Result<DepthImage, AlignError> {
        let mut out = DepthImage {
            width: 0,
            height: 0,
            data: Vec::new(),
            scale_m: depth.scale_m,
        };
        self.align_into(depth, &mut out)?;
        Ok(out)
    }

    /// [`align`](Self::align) into an existing image, reusing its buffer (no allocation once the
    /// buffer has the colour image's size). `out` is left untouched on error.
    pub fn align_into(&self, depth: &DepthImage, out: &mut DepthImage) -> Result<(), AlignError> {
        if depth.width != self.depth.width || depth.height != self.depth.height {
            return Err(AlignError::InputSize {
                got_width: depth.width,
                got_height: depth.height,
                width: self.depth.width,
                height: self.depth.height,
            });
        }
        let expected = depth.width as usize * depth.height as usize;
        if depth.data.len() != expected {
            return Err(AlignError::InputLength {
                len: depth.data.len(),
                width: depth.width,
                height: depth.height,
                expected,
            });
        }
        if !(depth.scale_m.is_finite() && depth.scale_m > 0.0) {
            return Err(AlignError::BadScale(depth.scale_m));
        }
        out.width = self.color.width;
        out.height = self.color.height;
        out.scale_m = depth.scale_m;
        out.data.clear();
        out.data
            .resize(self.color.width as usize * self.color.height as usize, 0);
        if self.color.distortion.is_none() {
            self.splat::<false>(depth, &mut out.data);
        } else {
            self.splat::<true>(depth, &mut out.data);
        }
        Ok(())
    }

    /// The per-pixel loop; `DISTORTED` picks the colour projection at compile time.
    ///
    /// Each depth row is done in chunks of [`CHUNK`] pixels and three passes: the corner
    /// projections (branch-free, so it vectorises), the colour lens for a distorted colour camera,
    /// the covered rectangles (branch-free again), then the z-buffered fill.
    fn splat<const DISTORTED: bool>(&self, depth: &DepthImage, out: &mut [u16]) {
        let inv_scale = 1.0 / depth.scale_m;
        let tr = &self.depth_to_color.translation;
        // The translation in raw depth units, so that points are `raw * (R ray) + t'`.
        let (tx, ty, tz) = (
            (tr[0] * inv_scale) as f32,
            (tr[1] * inv_scale) as f32,
            (tr[2] * inv_scale) as f32,
        );
        let k = &self.color.intrinsics;
        let (fx, fy, cx, cy) = (k.fx as f32, k.fy as f32, k.cx as f32, k.cy as f32);
        let distortion = self.color.distortion;
        let bounds = self.color_bounds;
        let (cw, ch) = (self.color.width as f32, self.color.height as f32);
        let (cols, rows) = (self.color.width as usize, self.color.height as usize);
        let dw = self.depth.width as usize;
        let stride = dw + 1;
        let [qx, qy, qz] = &self.corners;

        // Per chunk: colour-frame depth (0 = skip), the two corners' normalised colour
        // coordinates, then the covered colour pixel ranges `x0..x1`, `y0..y1`.
        let mut zc = [0f32; CHUNK];
        let mut xa = [0f32; CHUNK];
        let mut ya = [0f32; CHUNK];
        let mut xb = [0f32; CHUNK];
        let mut yb = [0f32; CHUNK];
        let mut x0 = [0i32; CHUNK];
        let mut x1 = [0i32; CHUNK];
        let mut y0 = [0i32; CHUNK];
        let mut y1 = [0i32; CHUNK];

        for (v, row) in depth.data.chunks_exact(dw).enumerate() {
            let top = v * stride;
            let bottom = (v + 1) * stride + 1;
            let center_z = &self.center_z[v * dw..(v + 1) * dw];
            for start in (0..dw).step_by(CHUNK) {
                let n = CHUNK.min(dw - start);
                let raw = &row[start..start + n];
                let rz = &center_z[start..start + n];
                let (ax, ay, az) = (
                    &qx[top + start..top + start + n],
                    &qy[top + start..top + start + n],
                    &qz[top + start..top + start + n],
                );
                let (bx, by, bz) = (
                    &qx[bottom + start..bottom + start + n],
                    &qy[bottom + start..bottom + start + n],
                    &qz[bottom + start..bottom + start + n],
                );
                // Pass 1: project both corners. Invalid pixels (no depth, a ray that did not
                // undistort (NaN), a corner behind the colour camera, a depth outside 1..=65535)
                // get zc = 0.
                for i in 0..n {
                    let z = raw[i] as f32;
                    let pa = z * az[i] + tz;
                    let pb = z * bz[i] + tz;
                    let (ia, ib) = (1.0 / pa, 1.0 / pb);
                    xa[i] = (z * ax[i] + tx) * ia;
                    ya[i] = (z * ay[i] + ty) * ia;
                    xb[i] = (z * bx[i] + tx) * ib;
                    yb[i] = (z * by[i] + ty) * ib;
                    let c = z * rz[i] + tz;
                    let ok = raw[i] != 0 && pa > 0.0 && pb > 0.0 && (0.5..65535.5).contains(&c);
                    zc[i] = if ok { c } else { 0.0 };
                }
                // Pass 2 (distorted colour only): the lens, inside the worthwhile bounds.
                if DISTORTED {
                    for i in 0..n {
                        if zc[i] == 0.0 {
                            continue;
                        }
                        let inside = |x: f32, y: f32| match bounds {
                            Some(b) => (b[0]..=b[1]).contains(&x) && (b[2]..=b[3]).contains(&y),
                            None => true,
                        };
                        if !(inside(xa[i], ya[i]) && inside(xb[i], yb[i])) {
                            zc[i] = 0.0;
                            continue;
                        }
                        let (x, y) = distortion.distort(xa[i] as f64, ya[i] as f64);
                        (xa[i], ya[i]) = (x as f32, y as f32);
                        let (x, y) = distortion.distort(xb[i] as f64, yb[i] as f64);
                        (xb[i], yb[i]) = (x as f32, y as f32);
                    }
                }
                // Pass 3: the colour pixel centres `k` with `lo - m <= k < hi + m`, clamped to the
                // image (NaN and infinities clamp too; their pixels have zc = 0 and are skipped).
                for i in 0..n {
                    let (ua, ub) = (fx * xa[i] + cx, fx * xb[i] + cx);
                    let (va, vb) = (fy * ya[i] + cy, fy * yb[i] + cy);
                    x0[i] = ceil_clamped(ua.min(ub) - SEAM_MARGIN_PX, cw);
                    x1[i] = ceil_clamped(ua.max(ub) + SEAM_MARGIN_PX, cw);
                    y0[i] = ceil_clamped(va.min(vb) - SEAM_MARGIN_PX, ch);
                    y1[i] = ceil_clamped(va.max(vb) + SEAM_MARGIN_PX, ch);
                }
                // Pass 4: the z-buffered fill. The buffer keeps `min(o - 1, z - 1) + 1` with
                // wrapping arithmetic: an empty 0 wraps to 65535 and loses to anything, and
                // `z - 1 = 65535` leaves a cell unchanged (so masked-off cells can be "written").
                for i in 0..n {
                    if zc[i] == 0.0 || x0[i] >= x1[i] || y0[i] >= y1[i] {
                        continue;
                    }
                    // 1..=65535 by pass 1.
                    let zm1 = (zc[i] + 0.5) as u16 - 1;
                    let (c0, r0) = (x0[i] as usize, y0[i] as usize);
                    let (nc, nr) = (x1[i] as usize - c0, y1[i] as usize - r0);
                    if nc <= 3 && nr <= 3 && c0 + 3 <= cols && r0 + 3 <= rows {
                        // The common case (a footprint of at most 3x3 colour pixels away from the
                        // right and bottom edges): a branch-free masked 3x3 update.
                        let cz: [u16; 3] =
                            std::array::from_fn(|c| if c < nc { zm1 } else { u16::MAX });
                        for dy in 0..3 {
                            let rz = if dy < nr { cz } else { [u16::MAX; 3] };
                            let at = (r0 + dy) * cols + c0;
                            for (o, z) in out[at..at + 3].iter_mut().zip(rz) {
                                *o = o.wrapping_sub(1).min(z).wrapping_add(1);
                            }
                        }
                    } else {
                        for y in r0..r0 + nr {
                            for o in &mut out[y * cols + c0..y * cols + c0 + nc] {
                                *o = o.wrapping_sub(1).min(zm1).wrapping_add(1);
                            }
                        }
                    }
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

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

    /// A tiny deterministic PRNG (SplitMix64).
    struct Rng(u64);
    impl Rng {
        fn next_u64(&mut self) -> u64 {
            self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
            let mut z = self.0;
            z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
            z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
            z ^ (z >> 31)
        }
        /// Uniform in `[0, 1)`.
        fn f(&mut self) -> f64 {
            (self.next_u64() >> 11) as f64 / (1u64 << 53) as f64
        }
        fn range(&mut self, lo: f64, hi: f64) -> f64 {
            lo + (hi - lo) * self.f()
        }
        fn below(&mut self, n: u64) -> u64 {
            self.next_u64() % n
        }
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
            let a = DepthAligner::new(depth, color, pose)
                .unwrap_or_else(|e| panic!("case {case}: {e}"));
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
            let scale_m = [0.001, 0.0001, rng.range(0.0002, 0.005)][rng.below(3) as usize];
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
}
