//! # rotrack-sim
//!
//! A deterministic synthetic world for RGB-D + IMU tracking, with ground truth: a D435i-like
//! camera on a robot that drives down a textured corridor, turns and shakes, among walking people,
//! pillars, thin poles and crossing panels. No public data set has MOT ground truth together with
//! IMU and depth; this one is made honestly from a scene model, so every number is known.
//! The output is the project's RGB-D + IMU sequence format (`docs/FORMAT.md`), written with
//! `rotrack_rgbd::RgbdWriter`.
//!
//! Same scenario, seed and frame count give the same bytes: all randomness comes from a
//! xoshiro256++ generator in this crate, drawn per named stream and per frame, so frames can be
//! rendered in parallel (rows and frames both run on rayon) without changing the output.
//!
//! ## Ground truth
//! - `gt/gt.txt`: full, unclipped boxes (bounds of the projected body surfaces) and visibility
//!   = visible pixels / full-silhouette pixels, times the fraction of the box inside the image
//!   (so truncation at the border counts, as in MOT17).
//! - `gt/points.csv`: the 3D target point per person, on the torso surface at 0.6 of the body height,
//!   where the camera ray toward the torso axis meets it (the column `visibility` repeats the
//!   person's visibility).
//! - `gt/rotation.csv`: the exact camera rotation between frames.
//! - `gt/warps.txt`: the **far-field, rotation-only** warp: the affine map closest (least squares
//!   over a 16 x 12 pixel grid) to the homography `K R K^-1` of the true rotation. The robot's
//!   translation (0.4 m/s by default, ~13 mm per frame) causes a depth-dependent parallax that no
//!   single warp holds; it is left out. An affine map cannot hold the perspective part of the
//!   homography: on `shaky` (frame-to-frame shifts up to ~20 px) the fit is off by about 1 px on
//!   average over the image and in its central half, and by up to ~6 px in the corners. The exact
//!   homography follows from `gt/rotation.csv` and the intrinsics.
//! - `gt/instances/*.png`: per-pixel ids of the first surface hit (0 = not a person).
//!
//! ## Scenario keys (defaults)
//! `name = "sim"`, `frames = 300`, `fps = 30`;
//! `[camera]` width 640, height 480, fx = fy = 615, cx/cy image centre, mount_height_m 0.9, tilt_deg 4;
//! `[depth]` scale_m 0.001, min_m 0.2, max_m 10, sigma_k 0.0037 (σ = k z²), hole_fraction 0.01,
//! baseline_m 0.05 (stereo shadow band);
//! `[robot]` speed_mps 0.4, yaw_amp_deg 15, yaw_period_s 8, sway_pitch_deg 1, sway_roll_deg 1,
//! sway_hz 0.8, vibration_deg 0.05, vibration_hz [11, 17], bump_rate_hz 0, bump_deg 2, bounce_m 0.005,
//! bounce_hz 1.8;
//! `[world]` half_width_m 7, ceiling_m 4, pillar_spacing_m 7, pillar_radius_m 0.3, pillar_offset_m 5;
//! `[people]` count 5, height 1.6-1.9 m, speed 0.8-1.5 m/s, gait_bob_m 0.04, near_m 3, far_m 9,
//! lateral_m 4, pause_prob 0.15;
//! `[occluders]` crossers 2, duration 0.5-2 s, width 0.6-1.4 m, top 1.0-2.2 m, centre_poles 1,
//! pole_radius_m 0.08;
//! `[imu]` rate_hz 200, gyro_noise_dps 0.1, gyro_bias_dps 0.2, gyro_quant_dps 0.1,
//! accel_noise_mps2 0.02, time_offset_s 0;
//! `[detector]` recall 0.95, min_visibility 0.15, full_visibility 0.6, jitter 0.03, visible_pull 0.5,
//! false_positives 0.3, score_noise 0.08.

pub mod detector;
pub mod error;
pub mod imu;
pub mod math;
pub mod motion;
pub mod render;
pub mod rng;
pub mod scenario;
pub mod scene;
pub mod texture;
pub mod truth;

use std::path::{Path, PathBuf};
use std::time::Instant;

use rayon::prelude::*;
use std::sync::Arc;

use rotrack_core::{
    Affine2, BBox, ColorImage, DepthImage, Detection, Frame, ImuSample, TrackOutput,
};
use rotrack_rgbd::{CameraFile, ColorCamera, DepthCamera, GtPoint, ImuMount, RgbdWriter};

pub use error::{Result, SimError};
pub use scenario::Scenario;

use crate::math::Mat3;
use crate::motion::Trajectory;
use crate::render::{CameraPose, Rendered, Renderer};
use crate::rng::Rng;
use crate::scene::World;

/// One person's ground truth on one frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GtObject {
    /// Ground-truth id.
    pub id: u64,
    /// The full, unclipped box.
    pub bbox: BBox,
    /// Visible fraction 0..1.
    pub visibility: f64,
    /// Camera-frame target point (metres).
    pub point: [f64; 3],
    /// Its projection.
    pub uv: (f64, f64),
}

/// Everything the simulator produces for one frame.
#[derive(Debug, Clone)]
pub struct FrameData {
    /// 1-based frame index.
    pub index: u32,
    /// Camera timestamp, seconds.
    pub t: f64,
    /// The rendered images and pixel counts.
    pub image: Rendered,
    /// People in view (the rows of `gt/gt.txt` and `gt/points.csv`).
    pub gt: Vec<GtObject>,
    /// The simulated detections.
    pub detections: Vec<Detection>,
    /// The rotation from the previous frame (identity on frame 1).
    pub rotation: Mat3,
    /// The true (rotation-only, affine-fitted) warp from the previous frame.
    pub warp: Affine2,
}

impl FrameData {
    /// This frame as the pipeline sees it: the depth image and the colour intrinsics of `camera`
    /// (the simulator's [`Simulator::camera_file`]), and the colour image when `with_color`.
    pub fn to_frame(&self, camera: &CameraFile, with_color: bool) -> Frame {
        let (width, height) = (camera.color.width, camera.color.height);
        Frame {
            index: self.index,
            width,
            height,
            color: with_color.then(|| {
                Arc::new(ColorImage {
                    width,
                    height,
                    data: self.image.color.clone(),
                })
            }),
            depth: Some(Arc::new(DepthImage {
                width,
                height,
                data: self.image.depth.clone(),
                scale_m: camera.depth.scale_m,
            })),
            intrinsics: Some(camera.intrinsics()),
            ..Default::default()
        }
    }

    /// The people in view as tracks with their true boxes (score 1, no point yet): the "true
    /// tracks" of evaluations that leave the tracker out.
    pub fn gt_tracks(&self) -> Vec<TrackOutput> {
        self.gt
            .iter()
            .map(|g| TrackOutput {
                frame: self.index,
                id: g.id,
                bbox: g.bbox,
                score: 1.0,
                class_id: 0,
                det_index: None,
                point: None,
            })
            .collect()
    }

    /// Whether `g`'s target point is hidden: the instance map shows another surface at its pixel
    /// (rounded and clamped into the image of `camera`).
    pub fn point_hidden(&self, g: &GtObject, camera: &CameraFile) -> bool {
        let (w, h) = (camera.color.width, camera.color.height);
        let u = g.uv.0.round().clamp(0.0, (w - 1) as f64) as usize;
        let v = g.uv.1.round().clamp(0.0, (h - 1) as f64) as usize;
        self.image.instance[v * w as usize + u] as u64 != g.id
    }
}

/// A scenario and seed, ready to render any frame.
#[derive(Debug, Clone)]
pub struct Simulator {
    scenario: Scenario,
    seed: u64,
    trajectory: Trajectory,
    world: World,
    renderer: Renderer,
}

impl Simulator {
    /// Plans the trajectory, the people and the occluders.
    pub fn new(scenario: Scenario, seed: u64) -> Self {
        let trajectory = Trajectory::new(&scenario, seed);
        let world = World::new(&scenario, seed, &trajectory);
        let renderer = Renderer::new(&scenario, seed);
        Simulator {
            scenario,
            seed,
            trajectory,
            world,
            renderer,
        }
    }

    /// The scenario.
    pub fn scenario(&self) -> &Scenario {
        &self.scenario
    }

    /// The camera trajectory.
    pub fn trajectory(&self) -> &Trajectory {
        &self.trajectory
    }

    /// The camera file describing this simulator's camera and IMU.
    pub fn camera_file(&self) -> CameraFile {
        let s = &self.scenario;
        let (cx, cy) = s.principal_point();
        CameraFile {
            color: ColorCamera {
                fx: s.camera.fx,
                fy: s.camera.fy,
                cx,
                cy,
                width: s.camera.width,
                height: s.camera.height,
                ..Default::default()
            },
            depth: DepthCamera {
                scale_m: s.depth.scale_m,
                min_m: s.depth.min_m,
                max_m: s.depth.max_m,
            },
            imu: ImuMount {
                rotation: math::IDENTITY,
                time_offset_s: s.imu.time_offset_s,
                rate_hz: s.imu.rate_hz,
                ..Default::default()
            },
            ..Default::default()
        }
    }

    /// The camera timestamp of frame `index` (1-based), rounded to the microsecond as the IMU
    /// stamps are: a recording's integer nanosecond stamps then carry exactly the same times.
    pub fn frame_time(&self, index: u32) -> f64 {
        ((index - 1) as f64 / self.scenario.fps * 1e6).round() / 1e6
    }

    fn pose(&self, t: f64) -> CameraPose {
        CameraPose {
            position: self.trajectory.position(t),
            rotation: self.trajectory.rotation(t),
        }
    }

    /// Renders frame `index` and computes its ground truth and detections.
    pub fn frame(&self, index: u32) -> FrameData {
        let s = &self.scenario;
        let t = self.frame_time(index);
        let pose = self.pose(t);
        let bodies = self.world.bodies_at(t, pose.position, s.depth.max_m + 12.0);
        let n_people = self.world.people.len();
        let image = self.renderer.render(index, &pose, &bodies, n_people);
        let (w, h) = (s.camera.width as f64, s.camera.height as f64);
        let (cx, cy) = s.principal_point();
        let mut gt = Vec::new();
        let mut targets = Vec::new();
        for (k, person) in self.world.people.iter().enumerate() {
            let body = &bodies[k];
            let Some(full) = truth::full_box(&self.renderer, &pose, body) else {
                continue;
            };
            let area = full.width() * full.height();
            let inside = (full.x2.min(w) - full.x1.max(0.0)).max(0.0)
                * (full.y2.min(h) - full.y1.max(0.0)).max(0.0);
            let px = image.people[k];
            if area <= 0.0 || inside / area < 0.25 || px.full == 0 {
                continue;
            }
            let visibility = (px.visible as f64 / px.full as f64 * inside / area).clamp(0.0, 1.0);
            let world_point = truth::torso_point(&pose, body, person.torso_axis_point(t));
            let c = math::mul_t_vec(&pose.rotation, math::sub(world_point, pose.position));
            let uv = (
                s.camera.fx * c[0] / c[2] + cx,
                s.camera.fy * c[1] / c[2] + cy,
            );
            let visibility = (visibility * 1e4).round() / 1e4;
            let bbox = detector::round_box(full);
            gt.push(GtObject {
                id: person.id as u64,
                bbox,
                visibility,
                point: c,
                uv,
            });
            targets.push(detector::Target {
                full,
                visible: px.visible_box.map(|b| {
                    BBox::new(
                        b[0] as f64,
                        b[1] as f64,
                        b[2] as f64 + 1.0,
                        b[3] as f64 + 1.0,
                    )
                }),
                visibility,
            });
        }
        let mut rng = Rng::indexed(self.seed, "detector", index as u64);
        let detections = detector::detect(&s.detector, &targets, w, h, &mut rng);
        let rotation = if index == 1 {
            math::IDENTITY
        } else {
            self.trajectory
                .relative_rotation(self.frame_time(index - 1), t)
        };
        let warp = if index == 1 {
            Affine2::IDENTITY
        } else {
            let hm = truth::rotation_homography(s.camera.fx, s.camera.fy, cx, cy, &rotation);
            truth::fit_affine(&hm, w, h)
        };
        FrameData {
            index,
            t,
            image,
            gt,
            detections,
            rotation,
            warp,
        }
    }

    /// The IMU samples of the whole sequence (IMU clock) and the gyro bias drawn (rad/s).
    pub fn imu(&self) -> (Vec<ImuSample>, [f64; 3]) {
        imu::synthesize(&self.scenario, self.seed, &self.trajectory)
    }
}

/// How [`generate`] runs.
#[derive(Debug, Clone, Default)]
pub struct Options {
    /// Overrides the scenario's frame count.
    pub frames: Option<u32>,
    /// Shows a progress bar on stderr.
    pub progress: bool,
}

/// What [`generate`] wrote.
#[derive(Debug, Clone)]
pub struct Summary {
    /// The sequence folder.
    pub dir: PathBuf,
    /// Frames written.
    pub frames: u32,
    /// Ground-truth rows.
    pub gt_boxes: usize,
    /// Detection rows.
    pub detections: usize,
    /// IMU samples.
    pub imu_samples: usize,
    /// Mean visibility over the ground-truth rows.
    pub mean_visibility: f64,
    /// Wall-clock seconds.
    pub seconds: f64,
}

/// Writes a PNG with fast deflate and the `Sub` filter (the adaptive filter tries five filters per
/// row; on these images it buys little compression for much time).
fn save_png(
    path: &Path,
    bytes: &[u8],
    w: u32,
    h: u32,
    color: image::ExtendedColorType,
) -> Result<()> {
    use image::ImageEncoder;
    let file = std::fs::File::create(path).map_err(|e| SimError::io(path, e))?;
    let enc = image::codecs::png::PngEncoder::new_with_quality(
        std::io::BufWriter::new(file),
        image::codecs::png::CompressionType::Fast,
        image::codecs::png::FilterType::Sub,
    );
    enc.write_image(bytes, w, h, color)
        .map_err(|e| SimError::io(path, std::io::Error::other(e.to_string())))
}

/// Native-endian bytes of 16-bit samples, as the PNG encoder expects them.
fn u16_bytes(v: &[u16]) -> Vec<u8> {
    v.iter().flat_map(|x| x.to_ne_bytes()).collect()
}

fn save_frame_images(dir: &Path, f: &FrameData, w: u32, h: u32) -> Result<()> {
    let img = dir.join("img1").join(format!("{:06}.png", f.index));
    save_png(&img, &f.image.color, w, h, image::ExtendedColorType::Rgb8)?;
    let depth = rotrack_rgbd::depth_path(dir, f.index);
    save_png(
        &depth,
        &u16_bytes(&f.image.depth),
        w,
        h,
        image::ExtendedColorType::L16,
    )?;
    let ids = rotrack_rgbd::instances_path(dir, f.index);
    save_png(
        &ids,
        &u16_bytes(&f.image.instance),
        w,
        h,
        image::ExtendedColorType::L16,
    )?;
    Ok(())
}

/// A scenario from a file, or from the embedded copies by name (`walk`, `shaky`, `occlusion`,
/// `crowd`) when no such file exists.
pub fn load_scenario(arg: &str) -> Result<Scenario> {
    let path = Path::new(arg);
    if path.is_file() {
        return Scenario::load(path);
    }
    if let Some(text) = embedded::get(arg) {
        return Scenario::parse(text, Path::new(&format!("<built-in {arg}>")));
    }
    let names: Vec<&str> = embedded::ALL.iter().map(|(n, _)| *n).collect();
    Err(SimError::scenario(
        arg,
        format!(
            "neither a file nor a built-in scenario ({})",
            names.join(", ")
        ),
    ))
}

/// Generates a whole sequence into `out` (created if needed) and returns a summary.
///
/// Frames are rendered and their PNGs encoded in parallel, in batches, and the text files are
/// written in frame order, so the output does not depend on the thread count.
pub fn generate(scenario: &Scenario, seed: u64, out: &Path, opts: &Options) -> Result<Summary> {
    let start = Instant::now();
    let mut scenario = scenario.clone();
    if let Some(n) = opts.frames {
        scenario.frames = n;
    }
    scenario.validate(Path::new("<options>"))?;
    let sim = Simulator::new(scenario, seed);
    let s = sim.scenario().clone();
    let camera = sim.camera_file();
    let mut writer = RgbdWriter::create(out, &s.name, s.fps, &camera)?;
    for sub in ["img1", "depth", "gt/instances"] {
        let d = out.join(sub);
        std::fs::create_dir_all(&d).map_err(|e| SimError::io(&d, e))?;
    }
    let provenance = format!(
        "# Written by rotrack-sim: regenerate with `rotrack sim --scenario <this file> --seed {seed}`.\n# seed = {seed}\n{}",
        toml::to_string(&s).map_err(|e| SimError::scenario(out.join("sim.toml"), e.to_string()))?
    );
    let prov_path = out.join("sim.toml");
    std::fs::write(&prov_path, provenance).map_err(|e| SimError::io(&prov_path, e))?;

    let (samples, _) = sim.imu();
    for smp in &samples {
        writer.write_imu(smp)?;
    }
    let bar = if opts.progress {
        let b = indicatif::ProgressBar::new(s.frames as u64);
        b.set_style(
            indicatif::ProgressStyle::with_template(
                "{prefix} [{bar:40}] {pos}/{len} frames ({per_sec}, eta {eta})",
            )
            .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar())
            .progress_chars("=> "),
        );
        b.set_prefix(format!("sim {}", s.name));
        b
    } else {
        indicatif::ProgressBar::hidden()
    };
    let (mut gt_rows, mut det_rows, mut vis_sum) = (0usize, 0usize, 0.0);
    let batch = 2 * rayon::current_num_threads().max(1) as u32;
    let mut first = 1u32;
    while first <= s.frames {
        let last = (first + batch - 1).min(s.frames);
        let frames: Vec<Result<FrameData>> = (first..=last)
            .into_par_iter()
            .map(|k| {
                let f = sim.frame(k);
                save_frame_images(out, &f, s.camera.width, s.camera.height)?;
                bar.inc(1);
                Ok(f)
            })
            .collect();
        for f in frames {
            let f = f?;
            writer.write_frame(f.index, f.t, None, None)?;
            for g in &f.gt {
                writer.write_gt_box(f.index, g.id, &g.bbox, g.visibility)?;
                writer.write_point(&GtPoint {
                    frame: f.index,
                    id: g.id,
                    xyz: g.point,
                    uv: g.uv,
                    visibility: g.visibility,
                })?;
                vis_sum += g.visibility;
            }
            for d in &f.detections {
                writer.write_detection(f.index, d)?;
            }
            writer.write_warp(f.index, &f.warp)?;
            writer.write_rotation(f.index, &f.rotation)?;
            gt_rows += f.gt.len();
            det_rows += f.detections.len();
        }
        first = last + 1;
    }
    writer.finish()?;
    bar.finish_and_clear();
    Ok(Summary {
        dir: out.to_path_buf(),
        frames: s.frames,
        gt_boxes: gt_rows,
        detections: det_rows,
        imu_samples: samples.len(),
        mean_visibility: if gt_rows > 0 {
            vis_sum / gt_rows as f64
        } else {
            0.0
        },
        seconds: start.elapsed().as_secs_f64(),
    })
}

/// The scenarios shipped in `configs/sim/`, embedded so `rotrack demo` needs no files.
pub mod embedded {
    /// `configs/sim/walk.toml`: a calm walk.
    pub const WALK: &str = include_str!("../../../configs/sim/walk.toml");
    /// `configs/sim/shaky.toml`: rough terrain, strong shake (the default of `rotrack demo`).
    pub const SHAKY: &str = include_str!("../../../configs/sim/shaky.toml");
    /// `configs/sim/occlusion.toml`: pillars, poles and crossing panels.
    pub const OCCLUSION: &str = include_str!("../../../configs/sim/occlusion.toml");
    /// `configs/sim/crowd.toml`: eight people.
    pub const CROWD: &str = include_str!("../../../configs/sim/crowd.toml");

    /// `(name, text)` of every embedded scenario.
    pub const ALL: [(&str, &str); 4] = [
        ("walk", WALK),
        ("shaky", SHAKY),
        ("occlusion", OCCLUSION),
        ("crowd", CROWD),
    ];

    /// The embedded scenario called `name`.
    pub fn get(name: &str) -> Option<&'static str> {
        ALL.iter().find(|(n, _)| *n == name).map(|(_, t)| *t)
    }
}
