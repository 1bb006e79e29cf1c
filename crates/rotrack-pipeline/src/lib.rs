//! # rotrack-pipeline
//!
//! Turns a tracker config (TOML) into a running pipeline, and is the one place where the stage order
//! lives. Per frame:
//!
//! 1. `detector` → detections;
//! 2. Kalman prediction of the tracks ([`rotrack_track::Tracker::predict`]);
//! 3. `motion` → the warp from the previous frame (camera motion from images, or robot motion from the
//!    IMU), applied to the predicted tracks;
//! 4. `associator` → matches; the tracker updates the lifecycle and reports tracks;
//! 5. `[locate]` / `[occlusion]` / `[segmenter]` (optional): each reported track's 3D target point
//!    from the depth image, moved onto the unoccluded part of the target by the segmenter when the
//!    occlusion detector triggers ([`rotrack_locate::TargetLocator`]).
//!
//! Config tables: `[detector]` and `[associator]` (required), `[motion]` (optional; absent = static
//! camera), `[tracker]` ([`rotrack_track::TrackerConfig`], optional), `[locate]`, `[occlusion]` and
//! `[segmenter]` (optional; absent = no 3D points), plus `name` and `description` strings. Component tables are `{ kind = "...", ... }` and are built from the registry, so any
//! plugin linked through the `rotrack` facade can be named. String fields may use `{sequence}`,
//! `{sequence_dir}` and `{config_dir}`.

use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use rotrack_core::registry::{parse_toml, read_toml, BuildContext};
use rotrack_core::{
    Associator, Detection, Detector, Error, Frame, MotionCompensator, MotionInput, Result,
    TrackOutput, Warp,
};
use rotrack_io::{open_sequence, FrameSource};
use rotrack_locate::{LocateStats, TargetLocator};
use rotrack_track::{Tracker, TrackerConfig};

/// A parsed tracker config: component tables kept as TOML until a sequence is known.
#[derive(Debug, Clone)]
pub struct PipelineConfig {
    /// The file it came from (or `<inline>`), for error messages.
    pub source: String,
    /// The folder of the file, for `{config_dir}`.
    pub config_dir: PathBuf,
    /// `name`: the variant's name (defaults to the file stem).
    pub name: String,
    /// `description`.
    pub description: String,
    /// `[detector]`.
    pub detector: toml::Table,
    /// `[motion]`, absent for a static camera.
    pub motion: Option<toml::Table>,
    /// `[associator]`.
    pub associator: toml::Table,
    /// `[tracker]`.
    pub tracker: TrackerConfig,
    /// `[locate]`: 3D target point options.
    pub locate: Option<toml::Table>,
    /// `[occlusion]`: the occlusion detector that triggers segmentation.
    pub occlusion: Option<toml::Table>,
    /// `[segmenter]`: the promptable segmenter.
    pub segmenter: Option<toml::Table>,
}

const TOP_LEVEL_KEYS: &[&str] = &[
    "base",
    "name",
    "description",
    "detector",
    "motion",
    "associator",
    "tracker",
    "locate",
    "occlusion",
    "segmenter",
];

/// Reads a config file with its `base` chain resolved: `base = "other.toml"` (relative to the file)
/// loads that config first and merges this one over it, table by table (keys here replace keys
/// there; nested tables merge, unless this file names another `kind`, which replaces the table). The
/// `name` and `description` of a base are not inherited. A `base` cycle is an error.
pub fn read_config_table(path: &Path) -> Result<toml::Table> {
    read_with_base(path, &mut Vec::new())
}

fn read_with_base(path: &Path, chain: &mut Vec<PathBuf>) -> Result<toml::Table> {
    let canonical = path.canonicalize().map_err(|e| Error::io(path, e))?;
    if chain.contains(&canonical) {
        return Err(Error::Config {
            role: "base".into(),
            kind: String::new(),
            source_name: path.display().to_string(),
            message: "the `base` chain loops back to this file".into(),
        });
    }
    chain.push(canonical);
    let mut table = read_toml(path)?;
    let Some(base) = table.remove("base") else {
        return Ok(table);
    };
    let Some(base) = base.as_str() else {
        return Err(Error::Config {
            role: "base".into(),
            kind: String::new(),
            source_name: path.display().to_string(),
            message: "`base` must be a file name".into(),
        });
    };
    let base_path = path.parent().unwrap_or(Path::new(".")).join(base);
    let mut merged = read_with_base(&base_path, chain)?;
    merged.remove("name");
    merged.remove("description");
    merge(&mut merged, table);
    Ok(merged)
}

fn merge(into: &mut toml::Table, over: toml::Table) {
    for (k, v) in over {
        match (into.get_mut(&k), v) {
            (Some(toml::Value::Table(a)), toml::Value::Table(b))
                if !b.contains_key("kind") || a.get("kind") == b.get("kind") =>
            {
                merge(a, b)
            }
            (_, v) => {
                into.insert(k, v);
            }
        }
    }
}

impl PipelineConfig {
    /// Reads a config file.
    pub fn from_file(path: &Path) -> Result<Self> {
        let table = read_config_table(path)?;
        let stem = path
            .file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_default();
        let dir = path.parent().map(Path::to_path_buf).unwrap_or_default();
        Self::from_table(table, &path.display().to_string(), &stem, dir)
    }

    /// Parses config text; `source` names it in errors and is the default name.
    pub fn from_str(text: &str, source: &str) -> Result<Self> {
        Self::from_table(
            parse_toml(text, source)?,
            source,
            source,
            PathBuf::from("."),
        )
    }

    fn from_table(
        mut t: toml::Table,
        source: &str,
        default_name: &str,
        config_dir: PathBuf,
    ) -> Result<Self> {
        let err = |role: &str, message: String| Error::Config {
            role: role.to_string(),
            kind: String::new(),
            source_name: source.to_string(),
            message,
        };
        if let Some(k) = t.keys().find(|k| !TOP_LEVEL_KEYS.contains(&k.as_str())) {
            return Err(err(
                "config",
                format!(
                    "unknown table or key `{k}`; expected one of {}",
                    TOP_LEVEL_KEYS.join(", ")
                ),
            ));
        }
        let mut table = |key: &str, required: bool| -> Result<Option<toml::Table>> {
            match t.remove(key) {
                Some(toml::Value::Table(tab)) => Ok(Some(tab)),
                Some(other) => Err(err(
                    key,
                    format!("`{key}` must be a table, found {}", other.type_str()),
                )),
                None if required => Err(err(key, format!("missing table `[{key}]`"))),
                None => Ok(None),
            }
        };
        let detector = table("detector", true)?.unwrap_or_default();
        let associator = table("associator", true)?.unwrap_or_default();
        let motion = table("motion", false)?;
        let locate = table("locate", false)?;
        let occlusion = table("occlusion", false)?;
        let segmenter = table("segmenter", false)?;
        let tracker = match table("tracker", false)? {
            Some(tab) => rotrack_core::registry::parse_config::<TrackerConfig>(&tab).map_err(
                |e| match e {
                    Error::Config { message, .. } => err("tracker", message),
                    other => other,
                },
            )?,
            None => TrackerConfig::default(),
        };
        let string =
            |t: &toml::Table, key: &str| t.get(key).and_then(|v| v.as_str()).map(str::to_string);
        Ok(PipelineConfig {
            source: source.to_string(),
            config_dir,
            name: string(&t, "name").unwrap_or_else(|| default_name.to_string()),
            description: string(&t, "description").unwrap_or_default(),
            detector,
            motion,
            associator,
            tracker,
            locate,
            occlusion,
            segmenter,
        })
    }

    /// The build context for a sequence folder: variables `sequence`, `sequence_dir`, `config_dir`,
    /// `seq_length`.
    pub fn context(
        &self,
        sequence_dir: &Path,
        seq_name: &str,
        seq_length: Option<u32>,
        frame_rate: Option<f64>,
    ) -> BuildContext {
        let mut ctx = BuildContext::new(self.source.clone())
            .with_var("sequence", seq_name)
            .with_var("sequence_dir", sequence_dir.display().to_string())
            .with_var("config_dir", self.config_dir.display().to_string());
        if let Some(n) = seq_length {
            ctx = ctx.with_var("seq_length", n.to_string());
        }
        ctx.frame_rate = frame_rate;
        ctx
    }
}

/// Accumulated wall time per stage.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct StageTimings {
    /// Frames processed.
    pub frames: u64,
    /// Detector.
    pub detect: Duration,
    /// Motion compensation (estimation only).
    pub motion: Duration,
    /// Tracker: prediction, warp, association and lifecycle update.
    pub track: Duration,
    /// 3D target points: depth sampling, occlusion checks and segmentation.
    pub locate: Duration,
}

impl StageTimings {
    /// Milliseconds per frame of a stage total.
    pub fn ms_per_frame(&self, d: Duration) -> f64 {
        if self.frames == 0 {
            0.0
        } else {
            d.as_secs_f64() * 1e3 / self.frames as f64
        }
    }
}

/// What happened on one frame, for per-frame reports and plots.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct FrameStats {
    /// 1-based frame index.
    pub frame: u32,
    /// Detector time, ms.
    pub detect_ms: f64,
    /// Motion compensation time, ms.
    pub motion_ms: f64,
    /// Tracker time (prediction, warp, association, lifecycle), ms.
    pub track_ms: f64,
    /// 3D target points (depth, occlusion checks, segmentation), ms.
    pub locate_ms: f64,
    /// Whether the segmenter ran on this frame.
    pub segmented: bool,
    /// Number of detections.
    pub detections: usize,
    /// Mean distance in pixels between the predicted (and motion-compensated) centre of each track
    /// matched in the first association stage and its detection's centre; `None` without such matches.
    pub prediction_error_px: Option<f64>,
}

/// A built pipeline for one sequence.
pub struct Pipeline {
    detector: Box<dyn Detector>,
    motion: Box<dyn MotionCompensator>,
    associator: Box<dyn Associator>,
    tracker: Tracker,
    timings: StageTimings,
    last_warp: Warp,
    last_stats: FrameStats,
    locator: Option<TargetLocator>,
}

impl Pipeline {
    /// Builds every component of `cfg` in `ctx` for a sequence at `frame_rate` fps.
    pub fn build(cfg: &PipelineConfig, ctx: &BuildContext, frame_rate: f64) -> Result<Self> {
        let detector = ctx.build::<dyn Detector>(&cfg.detector, "detector")?;
        let motion = match &cfg.motion {
            Some(t) => ctx.build::<dyn MotionCompensator>(t, "motion")?,
            None => Box::new(rotrack_core::NoMotion),
        };
        let associator = ctx.build::<dyn Associator>(&cfg.associator, "associator")?;
        let locator = TargetLocator::from_tables(
            ctx,
            cfg.locate.as_ref(),
            cfg.occlusion.as_ref(),
            cfg.segmenter.as_ref(),
        )?;
        Ok(Pipeline {
            locator,
            detector,
            motion,
            associator,
            tracker: Tracker::new(cfg.tracker.clone(), frame_rate),
            timings: StageTimings::default(),
            last_warp: Warp::IDENTITY,
            last_stats: FrameStats::default(),
        })
    }

    /// Whether any stage reads colour images.
    pub fn needs_color(&self) -> bool {
        self.detector.needs_color()
            || self.motion.needs_color()
            || self
                .locator
                .as_ref()
                .is_some_and(TargetLocator::needs_color)
    }

    /// Processes one frame and returns the reported tracks.
    pub fn step(&mut self, frame: &Frame) -> Result<Vec<TrackOutput>> {
        let t0 = Instant::now();
        let dets = self.detector.detect(frame)?;
        check_detections(frame, &dets)?;
        let t1 = Instant::now();
        self.tracker.predict();
        let t2 = Instant::now();
        let warp = self.motion.estimate(&MotionInput {
            frame,
            detections: &dets,
        })?;
        check_warp(frame, &warp)?;
        let t3 = Instant::now();
        self.tracker.apply_warp(&warp);
        let views = self.tracker.views();
        let assignment = self.associator.associate(&views, &dets);
        let prediction_error_px = mean_first_stage_error(&views, &dets, &assignment);
        let mut out = self.tracker.update(frame.index, &dets, &assignment);
        let t4 = Instant::now();
        let mut segmented = false;
        if let Some(loc) = self.locator.as_mut() {
            segmented = loc.locate(frame, &mut out)?.segmenter_calls > 0;
        }
        let t5 = Instant::now();
        self.last_warp = warp;
        let ms = |d: Duration| d.as_secs_f64() * 1e3;
        self.last_stats = FrameStats {
            frame: frame.index,
            detect_ms: ms(t1 - t0),
            motion_ms: ms(t3 - t2),
            track_ms: ms((t2 - t1) + (t4 - t3)),
            locate_ms: ms(t5 - t4),
            segmented,
            detections: dets.len(),
            prediction_error_px,
        };
        self.timings.frames += 1;
        self.timings.detect += t1 - t0;
        self.timings.motion += t3 - t2;
        self.timings.track += (t2 - t1) + (t4 - t3);
        self.timings.locate += t5 - t4;
        Ok(out)
    }

    /// The warp used on the last frame.
    pub fn last_warp(&self) -> Warp {
        self.last_warp
    }

    /// What happened on the last frame.
    pub fn last_stats(&self) -> FrameStats {
        self.last_stats
    }

    /// Stage timings so far.
    pub fn timings(&self) -> StageTimings {
        self.timings
    }

    /// Frames on which motion compensation fell back to the identity.
    pub fn motion_failures(&self) -> u64 {
        self.motion.failures()
    }

    /// Totals of the 3D target point stage, when it is on.
    pub fn locate_stats(&self) -> Option<LocateStats> {
        self.locator.as_ref().map(|l| *l.totals())
    }
}

fn mean_first_stage_error(
    views: &[rotrack_core::TrackView],
    dets: &[Detection],
    a: &rotrack_core::Assignment,
) -> Option<f64> {
    let (mut sum, mut n) = (0.0, 0usize);
    for m in a
        .matches
        .iter()
        .filter(|m| m.stage == rotrack_core::AssociationStage::First)
    {
        let (px, py) = views[m.track].bbox.center();
        let (dx, dy) = dets[m.detection].bbox.center();
        sum += ((px - dx).powi(2) + (py - dy).powi(2)).sqrt();
        n += 1;
    }
    (n > 0).then(|| sum / n as f64)
}

fn check_detections(frame: &Frame, dets: &[Detection]) -> Result<()> {
    for (i, d) in dets.iter().enumerate() {
        if !d.bbox.is_valid() || !d.score.is_finite() {
            return Err(Error::frame(
                frame.index,
                format!("detection {i} is invalid: {:?} score {}", d.bbox, d.score),
            ));
        }
    }
    Ok(())
}

fn check_warp(frame: &Frame, w: &Warp) -> Result<()> {
    let finite = match w {
        Warp::Affine(a) => a.is_finite(),
        Warp::Homography(h) => h.iter().flatten().all(|v| v.is_finite()),
    };
    if finite {
        Ok(())
    } else {
        Err(Error::frame(
            frame.index,
            format!("motion compensation returned a non-finite warp {w:?}"),
        ))
    }
}

/// Options of [`run_sequence`].
#[derive(Debug, Clone, Default)]
pub struct RunOptions {
    /// Overrides the sequence's frame rate (the reference outputs use 30 for every sequence).
    pub frame_rate: Option<f64>,
    /// Keep the warp and the [`FrameStats`] of every frame in the output.
    pub keep_warps: bool,
}

/// What a run produced.
#[derive(Debug, Clone)]
pub struct RunOutput {
    /// The sequence folder name.
    pub sequence: String,
    /// The config's name.
    pub config: String,
    /// Frames processed.
    pub frames: u32,
    /// Every reported track on every frame, in frame order.
    pub tracks: Vec<TrackOutput>,
    /// Stage timings.
    pub timings: StageTimings,
    /// Frames on which motion compensation fell back to the identity.
    pub motion_failures: u64,
    /// The warp of every frame, when asked for.
    pub warps: Vec<Warp>,
    /// Per-frame statistics, when asked for (with `keep_warps`).
    pub frame_stats: Vec<FrameStats>,
    /// Totals of the 3D target point stage, when it is on.
    pub locate: Option<LocateStats>,
}

/// The folder name of a sequence directory.
pub fn sequence_name(dir: &Path) -> String {
    dir.file_name()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_else(|| dir.display().to_string())
}

/// Runs a config over a whole sequence folder.
pub fn run_sequence(
    cfg: &PipelineConfig,
    sequence_dir: &Path,
    opts: &RunOptions,
) -> Result<RunOutput> {
    let mut source = open_sequence(sequence_dir)?;
    run_source(cfg, source.as_mut(), opts)
}

/// Runs a config over an opened frame source.
pub fn run_source(
    cfg: &PipelineConfig,
    source: &mut dyn FrameSource,
    opts: &RunOptions,
) -> Result<RunOutput> {
    let info = source.info().clone();
    let dir = source.dir().to_path_buf();
    let name = sequence_name(&dir);
    let frame_rate = opts.frame_rate.unwrap_or(info.frame_rate);
    if !(frame_rate.is_finite() && frame_rate > 0.0) {
        return Err(Error::component(
            "pipeline",
            format!("frame rate must be positive, got {frame_rate}"),
        ));
    }
    let ctx = cfg.context(&dir, &name, Some(info.seq_length), Some(frame_rate));
    let mut pipeline = Pipeline::build(cfg, &ctx, frame_rate)?;
    let want_color = pipeline.needs_color();
    let mut tracks = Vec::new();
    let mut warps = Vec::new();
    let mut frame_stats = Vec::new();
    let mut frames = 0;
    while let Some(frame) = source.next_frame(want_color) {
        let frame = frame?;
        tracks.extend(pipeline.step(&frame)?);
        if opts.keep_warps {
            warps.push(pipeline.last_warp());
            frame_stats.push(pipeline.last_stats());
        }
        frames += 1;
    }
    let failures = pipeline.motion_failures();
    if failures > 0 {
        tracing::warn!(sequence = %name, failures, "motion compensation fell back to the identity on some frames");
    }
    Ok(RunOutput {
        sequence: name,
        config: cfg.name.clone(),
        frames,
        tracks,
        timings: pipeline.timings(),
        motion_failures: failures,
        warps,
        frame_stats,
        locate: pipeline.locate_stats(),
    })
}
