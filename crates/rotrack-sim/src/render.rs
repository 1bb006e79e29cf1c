//! The ray caster: colour, noisy aligned depth, instance ids and per-person pixel counts.
//!
//! One ray per pixel through the pixel centre, rows in parallel with rayon. Each part's world
//! bounds are projected to a screen rectangle first, so a pixel only tests the few parts that can
//! cover it. The camera ray `R K^-1 (u, v, 1)` is left unnormalised, so the ray parameter of a hit
//! is its depth `z` in the camera frame.

use rayon::prelude::*;

use crate::math::{self, Mat3, Vec3};
use crate::rng::{hash3, unit_f64, NormalTable};
use crate::scenario::Scenario;
use crate::scene::{Body, Pattern, Shape};
use crate::texture::Texture;

/// Hits closer than this (metres along z) are ignored: the camera is never inside an object.
const T_MIN: f64 = 0.05;

/// Per-person pixel counts of one frame.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct PersonPixels {
    /// Pixels where a ray hits the person, occluded or not (its full silhouette inside the image).
    pub full: u32,
    /// Pixels where the person is the first hit.
    pub visible: u32,
    /// Bounds of the visible pixels `[x1, y1, x2, y2]` (inclusive), when any.
    pub visible_box: Option<[u32; 4]>,
}

impl PersonPixels {
    const EMPTY: PersonPixels = PersonPixels {
        full: 0,
        visible: 0,
        visible_box: None,
    };

    fn merge(&mut self, o: &PersonPixels) {
        self.full += o.full;
        self.visible += o.visible;
        self.visible_box = match (self.visible_box, o.visible_box) {
            (Some(a), Some(b)) => Some([
                a[0].min(b[0]),
                a[1].min(b[1]),
                a[2].max(b[2]),
                a[3].max(b[3]),
            ]),
            (a, b) => a.or(b),
        };
    }
}

/// One rendered frame.
#[derive(Debug, Clone)]
pub struct Rendered {
    /// RGB bytes, row-major.
    pub color: Vec<u8>,
    /// Raw depth (units of `depth.scale_m`, 0 = none), with noise, holes and range limits.
    pub depth: Vec<u16>,
    /// Instance ids (0 background, else the person id of the first hit).
    pub instance: Vec<u16>,
    /// Pixel counts per person, index `id - 1`.
    pub people: Vec<PersonPixels>,
}

/// The camera pose of a frame.
#[derive(Debug, Clone, Copy)]
pub struct CameraPose {
    /// Camera centre in the world.
    pub position: Vec3,
    /// World-from-camera rotation.
    pub rotation: Mat3,
}

/// The renderer of one scenario and seed (texture, noise tables, camera model).
#[derive(Debug, Clone)]
pub struct Renderer {
    width: usize,
    height: usize,
    fx: f64,
    fy: f64,
    cx: f64,
    cy: f64,
    depth: crate::scenario::DepthConfig,
    ceiling: f64,
    half_width: f64,
    texture: Texture,
    normals: NormalTable,
    seed: u64,
}

#[derive(Clone, Copy)]
struct Rect {
    body: usize,
    part: usize,
    x0: i32,
    x1: i32,
    y0: i32,
    y1: i32,
}

#[derive(Clone, Copy, PartialEq)]
enum Surface {
    Ground,
    Ceiling,
    Wall(f64),
    Part(usize, usize),
}

const LIGHT: Vec3 = [0.32, 0.45, 0.83];

impl Renderer {
    /// A renderer for the scenario's camera and world.
    pub fn new(s: &Scenario, seed: u64) -> Self {
        let (cx, cy) = s.principal_point();
        Renderer {
            width: s.camera.width as usize,
            height: s.camera.height as usize,
            fx: s.camera.fx,
            fy: s.camera.fy,
            cx,
            cy,
            depth: s.depth.clone(),
            ceiling: s.world.ceiling_m,
            half_width: s.world.half_width_m,
            texture: Texture::new(seed),
            normals: NormalTable::new(),
            seed,
        }
    }

    /// Projects a world point to pixels; `None` when it is closer than `T_MIN` in front.
    pub fn project(&self, pose: &CameraPose, p: Vec3) -> Option<(f64, f64, f64)> {
        let c = math::mul_t_vec(&pose.rotation, math::sub(p, pose.position));
        (c[2] > T_MIN).then(|| {
            (
                self.fx * c[0] / c[2] + self.cx,
                self.fy * c[1] / c[2] + self.cy,
                c[2],
            )
        })
    }

    fn screen_rect(&self, pose: &CameraPose, min: Vec3, max: Vec3) -> Option<(i32, i32, i32, i32)> {
        let (mut x0, mut y0, mut x1, mut y1) = (
            f64::INFINITY,
            f64::INFINITY,
            f64::NEG_INFINITY,
            f64::NEG_INFINITY,
        );
        let mut behind = 0;
        for k in 0..8 {
            let p = [
                if k & 1 == 0 { min[0] } else { max[0] },
                if k & 2 == 0 { min[1] } else { max[1] },
                if k & 4 == 0 { min[2] } else { max[2] },
            ];
            match self.project(pose, p) {
                Some((u, v, _)) => {
                    x0 = x0.min(u);
                    x1 = x1.max(u);
                    y0 = y0.min(v);
                    y1 = y1.max(v);
                }
                None => behind += 1,
            }
        }
        if behind == 8 {
            return None;
        }
        let (w, h) = (self.width as i32 - 1, self.height as i32 - 1);
        if behind > 0 {
            // Straddles the camera plane: the projection is unbounded, so test every pixel.
            return Some((0, w, 0, h));
        }
        let r = (
            (x0.floor() as i32 - 1).max(0),
            (x1.ceil() as i32 + 1).min(w),
            (y0.floor() as i32 - 1).max(0),
            (y1.ceil() as i32 + 1).min(h),
        );
        (r.0 <= r.1 && r.2 <= r.3).then_some(r)
    }

    /// Casts one ray from the camera centre along the unnormalised direction `d` (world frame)
    /// and returns the depth and the id of the body it hits first, among `bodies`, ignoring the
    /// static background.
    pub fn first_hit(&self, origin: Vec3, d: Vec3, bodies: &[Body]) -> Option<(f64, usize, usize)> {
        let mut best: Option<(f64, usize, usize)> = None;
        for (bi, b) in bodies.iter().enumerate() {
            for (pi, p) in b.parts.iter().enumerate() {
                let t = intersect(&p.shape, origin, d);
                if t < best.map_or(f64::INFINITY, |x| x.0) {
                    best = Some((t, bi, pi));
                }
            }
        }
        best
    }

    /// Renders frame `index` (1-based; it seeds the per-pixel noise) seen from `pose`.
    pub fn render(
        &self,
        index: u32,
        pose: &CameraPose,
        bodies: &[Body],
        n_people: usize,
    ) -> Rendered {
        let (w, h) = (self.width, self.height);
        let mut rects = Vec::new();
        for (bi, b) in bodies.iter().enumerate() {
            if self.screen_rect(pose, b.min, b.max).is_none() {
                continue;
            }
            for (pi, p) in b.parts.iter().enumerate() {
                let (mn, mx) = p.shape.bounds();
                if let Some((x0, x1, y0, y1)) = self.screen_rect(pose, mn, mx) {
                    rects.push(Rect {
                        body: bi,
                        part: pi,
                        x0,
                        x1,
                        y0,
                        y1,
                    });
                }
            }
        }
        let mut color = vec![0u8; w * h * 3];
        let mut depth = vec![0u16; w * h];
        let mut instance = vec![0u16; w * h];
        let rows: Vec<Vec<PersonPixels>> = color
            .par_chunks_mut(w * 3)
            .zip(depth.par_chunks_mut(w))
            .zip(instance.par_chunks_mut(w))
            .enumerate()
            .map(|(v, ((c, d), i))| {
                self.render_row(index, v, pose, bodies, &rects, n_people, c, d, i)
            })
            .collect();
        let mut people = vec![PersonPixels::EMPTY; n_people];
        for row in &rows {
            for (acc, r) in people.iter_mut().zip(row) {
                acc.merge(r);
            }
        }
        Rendered {
            color,
            depth,
            instance,
            people,
        }
    }

    #[allow(clippy::too_many_arguments)]
    fn render_row(
        &self,
        index: u32,
        v: usize,
        pose: &CameraPose,
        bodies: &[Body],
        rects: &[Rect],
        n_people: usize,
        color: &mut [u8],
        depth: &mut [u16],
        instance: &mut [u16],
    ) -> Vec<PersonPixels> {
        let r = &pose.rotation;
        let o = pose.position;
        let d0 = math::mul_vec(
            r,
            [
                (0.0 - self.cx) / self.fx,
                (v as f64 - self.cy) / self.fy,
                1.0,
            ],
        );
        let du = math::mul_vec(r, [1.0 / self.fx, 0.0, 0.0]);
        let active: Vec<Rect> = rects
            .iter()
            .filter(|q| q.y0 <= v as i32 && v as i32 <= q.y1)
            .copied()
            .collect();
        let mut stats = vec![PersonPixels::EMPTY; n_people];
        let mut z_row = vec![0f32; self.width];
        let mut full_seen = vec![false; n_people];
        for u in 0..self.width {
            let d = math::add(d0, math::scale(du, u as f64));
            let (mut t, mut surf) = self.background(o, d);
            full_seen.iter_mut().for_each(|f| *f = false);
            for q in &active {
                if (u as i32) < q.x0 || (u as i32) > q.x1 {
                    continue;
                }
                let body = &bodies[q.body];
                let ti = intersect(&body.parts[q.part].shape, o, d);
                if ti.is_finite() && body.id != 0 {
                    full_seen[body.id as usize - 1] = true;
                }
                if ti < t {
                    t = ti;
                    surf = Surface::Part(q.body, q.part);
                }
            }
            for (k, seen) in full_seen.iter().enumerate() {
                if *seen {
                    stats[k].full += 1;
                }
            }
            let mut id = 0u16;
            if let Surface::Part(bi, _) = surf {
                id = bodies[bi].id;
                if id != 0 {
                    let s = &mut stats[id as usize - 1];
                    s.visible += 1;
                    let (x, y) = (u as u32, v as u32);
                    s.visible_box = Some(match s.visible_box {
                        Some(b) => [b[0].min(x), y.min(b[1]), b[2].max(x), b[3].max(y)],
                        None => [x, y, x, y],
                    });
                }
            }
            instance[u] = id;
            z_row[u] = t as f32;
            let rgb = self.shade(index, u, v, o, d, t, surf, bodies);
            color[u * 3..u * 3 + 3].copy_from_slice(&rgb);
        }
        self.depth_row(index, v, &z_row, depth);
        stats
    }

    fn background(&self, o: Vec3, d: Vec3) -> (f64, Surface) {
        let mut t = f64::INFINITY;
        let mut s = Surface::Ground;
        if d[2] < 0.0 {
            t = -o[2] / d[2];
        } else if d[2] > 0.0 {
            t = (self.ceiling - o[2]) / d[2];
            s = Surface::Ceiling;
        }
        if d[1] != 0.0 {
            let wy = if d[1] > 0.0 {
                self.half_width
            } else {
                -self.half_width
            };
            let tw = (wy - o[1]) / d[1];
            if tw < t {
                t = tw;
                s = Surface::Wall(wy);
            }
        }
        (t, s)
    }

    #[allow(clippy::too_many_arguments)]
    fn shade(
        &self,
        index: u32,
        u: usize,
        v: usize,
        o: Vec3,
        d: Vec3,
        t: f64,
        surf: Surface,
        bodies: &[Body],
    ) -> [u8; 3] {
        let p = math::add(o, math::scale(d, t));
        let dd = math::dot(d, d);
        // Metres of surface one pixel covers (before the incidence factor).
        let px_m = t * dd.sqrt() / self.fx;
        let (base, n): ([f32; 3], Vec3) = match surf {
            Surface::Ground => {
                let texel = 0.01;
                let cos = (d[2].abs() / dd.sqrt()).max(0.05);
                let v = self
                    .texture
                    .sample(p[0] / texel, p[1] / texel, px_m / (texel * cos));
                (
                    [0.55 * v + 0.2, 0.5 * v + 0.18, 0.42 * v + 0.15],
                    [0.0, 0.0, 1.0],
                )
            }
            Surface::Ceiling => {
                let texel = 0.03;
                let cos = (d[2].abs() / dd.sqrt()).max(0.05);
                let v =
                    self.texture
                        .sample(p[0] / texel + 7000.0, p[1] / texel, px_m / (texel * cos));
                (
                    [0.5 * v + 0.3, 0.5 * v + 0.3, 0.5 * v + 0.32],
                    [0.0, 0.0, -1.0],
                )
            }
            Surface::Wall(wy) => {
                let texel = 0.02;
                let cos = (d[1].abs() / dd.sqrt()).max(0.05);
                let v = self.texture.sample(
                    p[0] / texel + 3000.0,
                    p[2] / texel + 100.0,
                    px_m / (texel * cos),
                );
                let tint = if wy > 0.0 {
                    [0.75, 0.62, 0.5]
                } else {
                    [0.5, 0.62, 0.72]
                };
                (
                    [tint[0] * v + 0.1, tint[1] * v + 0.1, tint[2] * v + 0.1],
                    [0.0, -wy.signum(), 0.0],
                )
            }
            Surface::Part(bi, pi) => {
                let part = &bodies[bi].parts[pi];
                let n = normal(&part.shape, p);
                let c = part.color;
                let base = match part.pattern {
                    Pattern::Plain => c,
                    Pattern::Textured => {
                        let texel = 0.01;
                        let along = if n[0].abs() > n[1].abs() { p[1] } else { p[0] };
                        let v =
                            self.texture
                                .sample(along / texel + 500.0, p[2] / texel, px_m / texel);
                        [c[0] * (0.5 + v), c[1] * (0.5 + v), c[2] * (0.5 + v)]
                    }
                    Pattern::Stripes => {
                        if (p[2] / 0.25).floor() as i64 % 2 == 0 {
                            c
                        } else {
                            [0.08, 0.08, 0.08]
                        }
                    }
                };
                (base, n)
            }
        };
        let lambert = math::dot(n, LIGHT).max(0.0) as f32;
        let shade = 0.55 + 0.45 * lambert;
        // A rational stand-in for exp(-t / 30): haze that hides far aliasing, at no exp() per pixel.
        let ft = (t / 30.0) as f32;
        let fog = 1.0 / (1.0 + ft + 0.5 * ft * ft);
        let hz = hash3(
            self.seed ^ 0xC010,
            index as u64,
            (v * self.width + u) as u64,
        );
        let mut out = [0u8; 3];
        for (k, o) in out.iter_mut().enumerate() {
            let lin = base[k] * shade * fog + 0.55 * (1.0 - fog);
            // Sensor noise of about ±2 levels.
            let noise = ((hz >> (k * 16)) & 0xff) as f32 / 255.0 * 4.0 - 2.0;
            *o = (lin * 255.0 + noise).clamp(0.0, 255.0) as u8;
        }
        out
    }

    fn depth_row(&self, index: u32, v: usize, z: &[f32], out: &mut [u16]) {
        let cfg = &self.depth;
        let w = self.width;
        for u in 0..w {
            let zt = z[u] as f64;
            let h = hash3(self.seed ^ 0xDE97, index as u64, (v * w + u) as u64);
            if !(zt >= cfg.min_m && zt <= cfg.max_m) || unit_f64(h) < cfg.hole_fraction {
                out[u] = 0;
                continue;
            }
            let zn = zt + cfg.sigma_k * zt * zt * self.normals.get(h.rotate_left(29)) as f64;
            let raw = (zn / cfg.scale_m).round();
            out[u] = if (1.0..=65535.0).contains(&raw) && (cfg.min_m..=cfg.max_m).contains(&zn) {
                raw as u16
            } else {
                0
            };
        }
        if cfg.baseline_m > 0.0 {
            // Stereo shadow: the background just left of a near edge is seen by one imager only.
            for u in 1..w {
                let (far, near) = (z[u - 1] as f64, z[u] as f64);
                if near < far - 0.1 && near > 0.0 {
                    let band =
                        (self.fx * cfg.baseline_m * (1.0 / near - 1.0 / far)).round() as usize;
                    let band = band.min(40);
                    out[u.saturating_sub(band)..u].fill(0);
                }
            }
        }
    }
}

/// Ray parameter of the first intersection of `o + t d` (t > `T_MIN`) with `shape`, or infinity.
#[inline]
pub fn intersect(shape: &Shape, o: Vec3, d: Vec3) -> f64 {
    match *shape {
        Shape::Capsule { a, b, r } => intersect_capsule(a, b, r, o, d),
        Shape::Cylinder { x, y, r, z0, z1 } => {
            let (ox, oy) = (o[0] - x, o[1] - y);
            let qa = d[0] * d[0] + d[1] * d[1];
            if qa < 1e-18 {
                return f64::INFINITY;
            }
            let qb = ox * d[0] + oy * d[1];
            let qc = ox * ox + oy * oy - r * r;
            let disc = qb * qb - qa * qc;
            if disc < 0.0 {
                return f64::INFINITY;
            }
            let t = (-qb - disc.sqrt()) / qa;
            let z = o[2] + t * d[2];
            if t > T_MIN && z >= z0 && z <= z1 {
                t
            } else {
                f64::INFINITY
            }
        }
        Shape::Cuboid { min, max } => {
            let (mut t0, mut t1) = (f64::NEG_INFINITY, f64::INFINITY);
            for i in 0..3 {
                if d[i].abs() < 1e-15 {
                    if o[i] < min[i] || o[i] > max[i] {
                        return f64::INFINITY;
                    }
                    continue;
                }
                let inv = 1.0 / d[i];
                let (mut a, mut b) = ((min[i] - o[i]) * inv, (max[i] - o[i]) * inv);
                if a > b {
                    std::mem::swap(&mut a, &mut b);
                }
                t0 = t0.max(a);
                t1 = t1.min(b);
            }
            if t0 <= t1 && t0 > T_MIN {
                t0
            } else {
                f64::INFINITY
            }
        }
    }
}

fn intersect_capsule(a: Vec3, b: Vec3, r: f64, o: Vec3, d: Vec3) -> f64 {
    let ba = math::sub(b, a);
    let oa = math::sub(o, a);
    let baba = math::dot(ba, ba);
    let dd = math::dot(d, d);
    let bard = math::dot(ba, d);
    let baoa = math::dot(ba, oa);
    let rdoa = math::dot(d, oa);
    let oaoa = math::dot(oa, oa);
    if baba > 1e-12 {
        // The side of the cylinder around the axis.
        let qa = baba * dd - bard * bard;
        let qb = baba * rdoa - baoa * bard;
        let qc = baba * oaoa - baoa * baoa - r * r * baba;
        if qa > 1e-12 {
            let disc = qb * qb - qa * qc;
            if disc < 0.0 {
                return f64::INFINITY;
            }
            let t = (-qb - disc.sqrt()) / qa;
            let y = baoa + t * bard;
            if y > 0.0 && y < baba {
                return if t > T_MIN { t } else { f64::INFINITY };
            }
            // Otherwise the hit is on one of the end caps.
            let oc = if y <= 0.0 { oa } else { math::sub(o, b) };
            return sphere(oc, r, d, dd);
        }
    }
    let ta = sphere(oa, r, d, dd);
    let tb = sphere(math::sub(o, b), r, d, dd);
    ta.min(tb)
}

#[inline]
fn sphere(oc: Vec3, r: f64, d: Vec3, dd: f64) -> f64 {
    let b = math::dot(oc, d);
    let c = math::dot(oc, oc) - r * r;
    let disc = b * b - dd * c;
    if disc < 0.0 {
        return f64::INFINITY;
    }
    let t = (-b - disc.sqrt()) / dd;
    if t > T_MIN {
        t
    } else {
        f64::INFINITY
    }
}

/// The outward surface normal of `shape` at a surface point `p`.
pub fn normal(shape: &Shape, p: Vec3) -> Vec3 {
    let n = match *shape {
        Shape::Capsule { a, b, .. } => {
            let ba = math::sub(b, a);
            let baba = math::dot(ba, ba);
            let h = if baba > 0.0 {
                (math::dot(math::sub(p, a), ba) / baba).clamp(0.0, 1.0)
            } else {
                0.0
            };
            math::sub(p, math::add(a, math::scale(ba, h)))
        }
        Shape::Cylinder { x, y, .. } => [p[0] - x, p[1] - y, 0.0],
        Shape::Cuboid { min, max } => {
            let mut best = (f64::INFINITY, [0.0, 0.0, 1.0]);
            for i in 0..3 {
                for (face, sign) in [(min[i], -1.0), (max[i], 1.0)] {
                    let e = (p[i] - face).abs();
                    if e < best.0 {
                        let mut n = [0.0; 3];
                        n[i] = sign;
                        best = (e, n);
                    }
                }
            }
            best.1
        }
    };
    let l = math::norm(n);
    if l > 0.0 {
        math::scale(n, 1.0 / l)
    } else {
        [0.0, 0.0, 1.0]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn capsule_and_cylinder_hits_are_at_the_surface() {
        let o = [0.0, 0.0, 0.0];
        let d = [1.0, 0.0, 0.0];
        let cap = Shape::Capsule {
            a: [5.0, 0.0, -1.0],
            b: [5.0, 0.0, 1.0],
            r: 0.5,
        };
        assert!((intersect(&cap, o, d) - 4.5).abs() < 1e-12);
        let sph = Shape::Capsule {
            a: [5.0, 0.0, 0.0],
            b: [5.0, 0.0, 0.0],
            r: 0.5,
        };
        assert!((intersect(&sph, o, d) - 4.5).abs() < 1e-12);
        let top = Shape::Capsule {
            a: [5.0, 0.0, -2.0],
            b: [5.0, 0.0, -0.2],
            r: 0.5,
        };
        let t = intersect(&top, o, d);
        assert!(t > 4.5 && t < 5.0, "{t}");
        let cyl = Shape::Cylinder {
            x: 3.0,
            y: 0.0,
            r: 0.25,
            z0: -1.0,
            z1: 1.0,
        };
        assert!((intersect(&cyl, o, d) - 2.75).abs() < 1e-12);
        let bx = Shape::Cuboid {
            min: [2.0, -1.0, -1.0],
            max: [3.0, 1.0, 1.0],
        };
        assert!((intersect(&bx, o, d) - 2.0).abs() < 1e-12);
        assert_eq!(intersect(&bx, o, [-1.0, 0.0, 0.0]), f64::INFINITY);
        let n = normal(&cap, [4.5, 0.0, 0.0]);
        assert!((n[0] + 1.0).abs() < 1e-12);
    }
}
