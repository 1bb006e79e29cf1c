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

use crate::distortion::Distortion;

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
    use rotrack_core::rotation::{check_rotation, RotationError};
    let r = &pose.rotation;
    match check_rotation(r, ROTATION_TOLERANCE) {
        Ok(()) => {}
        Err(RotationError::NotFinite { row, col, value }) => {
            return Err(AlignError::NonFiniteRotation { row, col, value })
        }
        Err(RotationError::NotOrthonormal { dot, expected, .. }) => {
            return Err(AlignError::NotOrthonormal {
                deviation: (dot - expected).abs(),
            })
        }
        Err(RotationError::Reflection { det }) => return Err(AlignError::Reflection { det }),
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
mod tests;
