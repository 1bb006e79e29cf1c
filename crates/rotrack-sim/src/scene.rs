//! The scene: walking people, pillars, thin poles and crossing panels, as primitives at a time.
//!
//! People walk piecewise-linear paths between waypoints that are drawn ahead of the robot (so they
//! stay in view); their limbs swing with the gait and their upper body bobs. Occlusion events are
//! scheduled: at an event time the person nearest the image centre is picked and an occluder is put
//! on its line of sight (a thin static pole that hides the box centre only, or a panel that crosses
//! the line of sight in about the event's duration).

use crate::math::{self, Vec3};
use crate::motion::Trajectory;
use crate::rng::Rng;
use crate::scenario::Scenario;

/// A primitive solid.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Shape {
    /// All points within `r` of the segment `a`-`b` (a sphere when `a == b`).
    Capsule {
        /// One end of the axis.
        a: Vec3,
        /// The other end.
        b: Vec3,
        /// Radius.
        r: f64,
    },
    /// A vertical cylinder from height `z0` to `z1` around `(x, y)`.
    Cylinder {
        /// Axis position.
        x: f64,
        /// Axis position.
        y: f64,
        /// Radius.
        r: f64,
        /// Bottom.
        z0: f64,
        /// Top.
        z1: f64,
    },
    /// An axis-aligned box.
    Cuboid {
        /// The low corner.
        min: Vec3,
        /// The high corner.
        max: Vec3,
    },
}

impl Shape {
    /// The axis-aligned bounds `(min, max)`.
    pub fn bounds(&self) -> (Vec3, Vec3) {
        match *self {
            Shape::Capsule { a, b, r } => (
                [a[0].min(b[0]) - r, a[1].min(b[1]) - r, a[2].min(b[2]) - r],
                [a[0].max(b[0]) + r, a[1].max(b[1]) + r, a[2].max(b[2]) + r],
            ),
            Shape::Cylinder { x, y, r, z0, z1 } => ([x - r, y - r, z0], [x + r, y + r, z1]),
            Shape::Cuboid { min, max } => (min, max),
        }
    }
}

/// How a surface is coloured.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Pattern {
    /// One colour with Lambert shading.
    Plain,
    /// Grey texture (pillars, panels).
    Textured,
    /// Horizontal hazard stripes (poles).
    Stripes,
}

/// A primitive with its colour.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Part {
    /// The solid.
    pub shape: Shape,
    /// Base colour, linear 0..1.
    pub color: [f32; 3],
    /// Surface pattern.
    pub pattern: Pattern,
}

/// A group of parts that moves together: a person (with its gt id) or an occluder (id 0).
#[derive(Debug, Clone, PartialEq)]
pub struct Body {
    /// Ground-truth id (1-based) for people, 0 for everything else.
    pub id: u16,
    /// The parts.
    pub parts: Vec<Part>,
    /// Index of the torso in `parts` (people only): the part that holds the 3D target point.
    pub torso: usize,
    /// World-space bounds of all parts.
    pub min: Vec3,
    /// World-space bounds of all parts.
    pub max: Vec3,
}

impl Body {
    fn new(id: u16, parts: Vec<Part>, torso: usize) -> Self {
        let mut min = [f64::INFINITY; 3];
        let mut max = [f64::NEG_INFINITY; 3];
        for p in &parts {
            let (a, b) = p.shape.bounds();
            for i in 0..3 {
                min[i] = min[i].min(a[i]);
                max[i] = max[i].max(b[i]);
            }
        }
        Body {
            id,
            parts,
            torso,
            min,
            max,
        }
    }
}

#[derive(Debug, Clone)]
struct Segment {
    t0: f64,
    t1: f64,
    p0: [f64; 2],
    p1: [f64; 2],
    dist0: f64,
}

/// One person's body and path.
#[derive(Debug, Clone)]
pub struct Person {
    /// Ground-truth id (1-based).
    pub id: u16,
    /// Body height, metres.
    pub height: f64,
    shirt: [f32; 3],
    trousers: [f32; 3],
    skin: [f32; 3],
    segments: Vec<Segment>,
    gait_bob: f64,
}

/// Where a person is at a time.
#[derive(Debug, Clone, Copy)]
pub struct PersonPose {
    /// Ground position.
    pub pos: [f64; 2],
    /// Walking direction (unit).
    pub heading: [f64; 2],
    /// Gait phase, radians.
    pub phase: f64,
    /// Whether the person is walking (limbs swing) or standing.
    pub walking: bool,
}

const STRIDE_M: f64 = 1.4;

impl Person {
    /// Pose at time `t`.
    pub fn pose(&self, t: f64) -> PersonPose {
        let i = self
            .segments
            .partition_point(|s| s.t1 < t)
            .min(self.segments.len() - 1);
        let s = &self.segments[i];
        let span = (s.t1 - s.t0).max(1e-9);
        let a = ((t - s.t0) / span).clamp(0.0, 1.0);
        let d = [s.p1[0] - s.p0[0], s.p1[1] - s.p0[1]];
        let len = (d[0] * d[0] + d[1] * d[1]).sqrt();
        let walking = len > 1e-6;
        // A standing person keeps facing the way it came.
        let heading = if walking {
            [d[0] / len, d[1] / len]
        } else {
            let prev = self.segments[..i].iter().rev().find(|p| {
                let e = [p.p1[0] - p.p0[0], p.p1[1] - p.p0[1]];
                e[0].abs() + e[1].abs() > 1e-6
            });
            prev.map(|p| {
                let e = [p.p1[0] - p.p0[0], p.p1[1] - p.p0[1]];
                let l = (e[0] * e[0] + e[1] * e[1]).sqrt();
                [e[0] / l, e[1] / l]
            })
            .unwrap_or([1.0, 0.0])
        };
        let dist = s.dist0 + a * len;
        PersonPose {
            pos: [s.p0[0] + a * d[0], s.p0[1] + a * d[1]],
            heading,
            phase: std::f64::consts::TAU * dist / STRIDE_M,
            walking,
        }
    }

    /// Ground velocity at `t` (m/s).
    pub fn velocity(&self, t: f64) -> [f64; 2] {
        let a = self.pose(t - 0.05).pos;
        let b = self.pose(t + 0.05).pos;
        [(b[0] - a[0]) / 0.1, (b[1] - a[1]) / 0.1]
    }

    /// The body at time `t`: torso, head, two arms, two legs.
    pub fn body(&self, t: f64) -> Body {
        let p = self.pose(t);
        let h = self.height;
        let k = h / 1.75;
        let swing = if p.walking { p.phase.sin() } else { 0.0 };
        let bob =
            self.gait_bob * 0.5 * (1.0 - (2.0 * p.phase).cos()) * if p.walking { 1.0 } else { 0.0 };
        let fwd = [p.heading[0], p.heading[1], 0.0];
        let side = [-p.heading[1], p.heading[0], 0.0];
        let at = |f: f64, s: f64, z: f64| -> Vec3 {
            [
                p.pos[0] + f * fwd[0] + s * side[0],
                p.pos[1] + f * fwd[1] + s * side[1],
                z,
            ]
        };
        let head_r = 0.11 * k;
        let hip_z = 0.52 * h + bob;
        let shoulder_z = 0.81 * h + bob;
        let head_z = h - head_r - self.gait_bob + bob;
        let torso_r = 0.16 * k;
        let mut parts = Vec::with_capacity(6);
        parts.push(Part {
            shape: Shape::Capsule {
                a: at(0.0, 0.0, hip_z + 0.02),
                b: at(0.0, 0.0, shoulder_z - 0.05 * k),
                r: torso_r,
            },
            color: self.shirt,
            pattern: Pattern::Plain,
        });
        parts.push(Part {
            shape: Shape::Capsule {
                a: at(0.0, 0.0, head_z),
                b: at(0.0, 0.0, head_z),
                r: head_r,
            },
            color: self.skin,
            pattern: Pattern::Plain,
        });
        for s in [-1.0, 1.0] {
            let leg_swing = 0.28 * k * swing * s;
            parts.push(Part {
                shape: Shape::Capsule {
                    a: at(0.0, 0.09 * k * s, hip_z),
                    b: at(leg_swing, 0.09 * k * s, 0.07),
                    r: 0.07 * k,
                },
                color: self.trousers,
                pattern: Pattern::Plain,
            });
            let arm_swing = -0.22 * k * swing * s;
            parts.push(Part {
                shape: Shape::Capsule {
                    a: at(0.0, 0.22 * k * s, shoulder_z - 0.03),
                    b: at(arm_swing, 0.24 * k * s, shoulder_z - 0.55 * k),
                    r: 0.045 * k,
                },
                color: self.shirt,
                pattern: Pattern::Plain,
            });
        }
        Body::new(self.id, parts, 0)
    }

    /// The point on the torso axis whose surface point is the ground-truth target (lower chest,
    /// close to the box centre that trackers start from).
    pub fn torso_axis_point(&self, t: f64) -> Vec3 {
        let p = self.pose(t);
        let bob =
            self.gait_bob * 0.5 * (1.0 - (2.0 * p.phase).cos()) * if p.walking { 1.0 } else { 0.0 };
        [p.pos[0], p.pos[1], 0.6 * self.height + bob]
    }
}

/// Everything in the world for one scenario and seed.
#[derive(Debug, Clone)]
pub struct World {
    /// The people (ids 1..=n).
    pub people: Vec<Person>,
    statics: Vec<Body>,
    crossers: Vec<Crosser>,
    /// Ceiling height.
    pub ceiling: f64,
    /// Walls at `y = ±half_width`.
    pub half_width: f64,
}

#[derive(Debug, Clone)]
struct Crosser {
    t_mid: f64,
    t_half: f64,
    p_mid: [f64; 2],
    vel: [f64; 2],
    half_w: f64,
    top: f64,
    color: [f32; 3],
}

fn clothes(rng: &mut Rng) -> [f32; 3] {
    // Saturated but not pure colours, so people differ from the grey world and from each other.
    let hue = rng.range(0.0, 6.0);
    let (s, v) = (rng.range(0.4, 0.85), rng.range(0.35, 0.9));
    rotrack_core::image::hsv_to_rgb(hue, s, v).map(|f| f as f32)
}

impl World {
    /// Builds the people's paths, the pillars and the scheduled occluders.
    pub fn new(s: &Scenario, seed: u64, traj: &Trajectory) -> Self {
        let duration = s.frames as f64 / s.fps;
        let pc = &s.people;
        let wall = s.world.half_width_m - 0.6;
        let mut people = Vec::new();
        for i in 0..pc.count {
            let mut rng = Rng::indexed(seed, "person", i as u64);
            let speed = rng.range(pc.speed_min_mps, pc.speed_max_mps);
            let waypoint = |rng: &mut Rng, t: f64| -> [f64; 2] {
                let (x, y, psi) = traj.robot_pose(t);
                let f = rng.range(pc.near_m, pc.far_m);
                let l = rng.range(-pc.lateral_m, pc.lateral_m);
                let (sn, cs) = psi.sin_cos();
                [
                    x + f * cs - l * sn,
                    (y + f * sn + l * cs).clamp(-wall, wall),
                ]
            };
            let mut t = -2.0;
            let t_first = rng.range(-2.0, 1.0);
            let mut p = waypoint(&mut rng, t_first);
            let mut segments = Vec::new();
            let mut dist = 0.0;
            while t < duration + 3.0 {
                // Aim where the robot will be on arrival: draw the random offsets once and refine
                // the arrival time once.
                let mut r2 = rng.clone();
                let guess = waypoint(&mut r2, t + 4.0);
                let eta = ((guess[0] - p[0]).hypot(guess[1] - p[1]) / speed).max(0.5);
                let q = waypoint(&mut rng, t + eta);
                let len = (q[0] - p[0]).hypot(q[1] - p[1]);
                let t1 = t + (len / speed).max(0.2);
                segments.push(Segment {
                    t0: t,
                    t1,
                    p0: p,
                    p1: q,
                    dist0: dist,
                });
                dist += len;
                t = t1;
                p = q;
                if rng.chance(pc.pause_prob) {
                    let t1 = t + rng.range(0.5, 2.0);
                    segments.push(Segment {
                        t0: t,
                        t1,
                        p0: p,
                        p1: p,
                        dist0: dist,
                    });
                    t = t1;
                }
            }
            let skin_v = rng.range(0.35, 0.85) as f32;
            people.push(Person {
                id: i as u16 + 1,
                height: rng.range(pc.height_min_m, pc.height_max_m),
                shirt: clothes(&mut rng),
                trousers: {
                    let c = clothes(&mut rng);
                    [c[0] * 0.5, c[1] * 0.5, c[2] * 0.6]
                },
                skin: [skin_v, skin_v * 0.78, skin_v * 0.62],
                segments,
                gait_bob: pc.gait_bob_m,
            });
        }

        let mut statics = Vec::new();
        let w = &s.world;
        let ceiling = w.ceiling_m;
        if w.pillar_spacing_m > 0.0 {
            let mut rng = Rng::new(seed, "pillars");
            let x_end = traj.robot_pose(duration + 3.0).0 + s.depth.max_m + 10.0;
            let mut x = -10.0;
            while x < x_end {
                for side in [-1.0, 1.0] {
                    let g = rng.range(0.5, 0.75) as f32;
                    statics.push(Body::new(
                        0,
                        vec![Part {
                            shape: Shape::Cylinder {
                                x: x + rng.range(-0.5, 0.5),
                                y: side * w.pillar_offset_m,
                                r: w.pillar_radius_m,
                                z0: 0.0,
                                z1: ceiling,
                            },
                            color: [g, g * 0.97, g * 0.92],
                            pattern: Pattern::Textured,
                        }],
                        0,
                    ));
                }
                x += w.pillar_spacing_m;
            }
        }

        let oc = &s.occluders;
        // The person nearest the image centre at time t, if one is in view at a useful distance.
        let pick = |t: f64| -> Option<(usize, [f64; 2], Vec3)> {
            let c = traj.position(t);
            let r = traj.rotation(t);
            let mut best: Option<(f64, usize)> = None;
            for (i, p) in people.iter().enumerate() {
                let q = p.torso_axis_point(t);
                let v = math::mul_t_vec(&r, math::sub(q, c));
                if v[2] < 2.0 || v[2] > 8.0 {
                    continue;
                }
                let off = (v[0] / v[2]).abs();
                if off < 0.35 && best.is_none_or(|(b, _)| off < b) {
                    best = Some((off, i));
                }
            }
            best.map(|(_, i)| (i, people[i].pose(t).pos, c))
        };
        let n_events = oc.centre_poles + oc.crossers;
        for k in 0..oc.centre_poles {
            let mut rng = Rng::indexed(seed, "pole", k as u64);
            let t = duration * (2 * k + 1) as f64 / (2 * n_events.max(1)) as f64;
            if let Some((_, q, c)) = pick(t) {
                let a = rng.range(0.4, 0.6);
                statics.push(Body::new(
                    0,
                    vec![Part {
                        shape: Shape::Cylinder {
                            x: c[0] + a * (q[0] - c[0]),
                            y: c[1] + a * (q[1] - c[1]),
                            r: oc.pole_radius_m,
                            z0: 0.0,
                            z1: ceiling,
                        },
                        color: [0.85, 0.7, 0.1],
                        pattern: Pattern::Stripes,
                    }],
                    0,
                ));
            }
        }
        let mut crossers = Vec::new();
        for k in 0..oc.crossers {
            let mut rng = Rng::indexed(seed, "crosser", k as u64);
            let t =
                duration * (2 * (k + oc.centre_poles) + 1) as f64 / (2 * n_events.max(1)) as f64;
            let Some((i, q, c)) = pick(t) else { continue };
            // Nearer the person than the camera, so the panel hides about one person, not the view.
            let a = rng.range(0.55, 0.8);
            let dur = rng.range(oc.duration_min_s, oc.duration_max_s);
            let width = rng.range(oc.width_min_m, oc.width_max_m);
            let los = [q[0] - c[0], q[1] - c[1]];
            let l = los[0].hypot(los[1]).max(1e-6);
            let sign = if rng.chance(0.5) { 1.0 } else { -1.0 };
            let n = [-los[1] / l * sign, los[0] / l * sign];
            // Follow the line of sight as camera and person move, plus a relative speed that makes
            // the panel sweep across the person (its width plus the person's width seen at the
            // panel's distance) in about `dur` seconds.
            let vp = people[i].velocity(t);
            let c2 = traj.position(t + 0.05);
            let vc = [(c2[0] - c[0]) / 0.05, (c2[1] - c[1]) / 0.05];
            let follow =
                a * (vp[0] * n[0] + vp[1] * n[1]) + (1.0 - a) * (vc[0] * n[0] + vc[1] * n[1]);
            let rel = (width + 0.5 * a) / dur;
            let speed = follow + rel;
            crossers.push(Crosser {
                t_mid: t,
                t_half: dur / 2.0 + 0.5,
                p_mid: [c[0] + a * los[0], c[1] + a * los[1]],
                vel: [n[0] * speed, n[1] * speed],
                half_w: width / 2.0,
                top: rng.range(oc.top_min_m, oc.top_max_m),
                color: clothes(&mut rng),
            });
        }
        World {
            people,
            statics,
            crossers,
            ceiling,
            half_width: s.world.half_width_m,
        }
    }

    /// Every body at time `t` within `range` metres ahead of or 3 m behind the point `near`
    /// (people first, in id order).
    pub fn bodies_at(&self, t: f64, near: Vec3, range: f64) -> Vec<Body> {
        let mut out: Vec<Body> = self.people.iter().map(|p| p.body(t)).collect();
        for b in &self.statics {
            if b.max[0] > near[0] - range && b.min[0] < near[0] + range {
                out.push(b.clone());
            }
        }
        for c in &self.crossers {
            if (t - c.t_mid).abs() > c.t_half {
                continue;
            }
            let dt = t - c.t_mid;
            let p = [c.p_mid[0] + c.vel[0] * dt, c.p_mid[1] + c.vel[1] * dt];
            out.push(Body::new(
                0,
                vec![Part {
                    shape: Shape::Cuboid {
                        min: [p[0] - 0.15, p[1] - c.half_w, 0.0],
                        max: [p[0] + 0.15, p[1] + c.half_w, c.top],
                    },
                    color: c.color,
                    pattern: Pattern::Textured,
                }],
                0,
            ));
        }
        out
    }
}
