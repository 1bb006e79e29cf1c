//! The node: subscriptions in, the tracker, publications out (see the crate docs for the topics).
//!
//! One thread does it all: it waits on every reader (`mio`), takes what arrived, assembles frames
//! ([`crate::assemble`]) and tracks the ones that are ready. While it tracks a frame, new samples
//! wait in the readers' histories (deep for the IMU), so none are lost to a slow frame; a frame
//! that a newer ready frame overtook is dropped and counted, unless `no_drop`.

mod annotate;
mod receive;

use std::collections::VecDeque;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant, SystemTime, UNIX_EPOCH};

use rotrack_camera::distortion::Distortion;
use rotrack_camera::undistort::Undistorter;
use rotrack_core::{ImuExtrinsics, ImuSample, Intrinsics};
use rotrack_pipeline::{CameraSetup, LiveFrame, LiveTracker, PipelineConfig};
use rotrack_ros::msgs::{
    CameraInfo, CompressedImage, Detection3DArray, Header, Image, MarkerArray, RosMessage,
    TransformStamped,
};
use rotrack_ros::{Serialization, TfTree};

use crate::assemble::{AssembleOptions, Assembled, Assembler};
use crate::dds::{domain_from_env, publisher_qos, Cdr, Domain, Writer};
use crate::error::Ros2Error;
use crate::inputs::{plan, subscribe, Input, Role, TopicNames};
use crate::names::{check_namespace, check_node_name, resolve, Remaps};
use crate::outputs::{markers_message, points_message, tracks_message};
use crate::stats::{NodeStats, Percentiles};
use annotate::Annotator;

const CDR: Serialization = Serialization::Cdr;
/// IMU samples held before the first frame (10 s at 400 Hz).
const MAX_IMU_QUEUE: usize = 4000;
/// A colour stamp this far before the previous one means the source restarted.
const JUMP_BACK_NS: i64 = 1_000_000_000;

/// What `rotrack ros2` was asked to do.
#[derive(Debug, Clone)]
pub struct NodeOptions {
    /// The tracker config (its `[source]` table names topics and the IMU rotation, like a
    /// recording's).
    pub config: PipelineConfig,
    /// The node's name (default `rotrack`).
    pub node_name: String,
    /// Its namespace (default `/`).
    pub namespace: String,
    /// Input topics (flags over `[source]` over the realsense-ros defaults).
    pub topics: TopicNames,
    /// `from:=to` rules.
    pub remaps: Vec<String>,
    /// The camera's frame rate, for the tracker's buffers (default: measured from the first
    /// stamps, else 30).
    pub frame_rate: Option<f64>,
    /// Reliable subscriptions, every frame tracked in order.
    pub no_drop: bool,
    /// Stop after this many frames.
    pub max_frames: Option<u64>,
    /// Stop when no colour frame came for this long after the first.
    pub idle_exit: Option<Duration>,
    /// Longest a frame waits for its depth, IMU window and detections (default 0.2 s, 2 s with
    /// `no_drop`).
    pub wait: Option<Duration>,
    /// How often the counts are logged.
    pub stats_every: Duration,
    /// Also publish `~/image_annotated` (the colour image with boxes, ids, points and tails, as
    /// `rotrack draw` draws them).
    pub annotated: bool,
}

impl NodeOptions {
    /// The defaults for a config.
    pub fn new(config: PipelineConfig) -> Self {
        NodeOptions {
            config,
            node_name: "rotrack".into(),
            namespace: "/".into(),
            topics: TopicNames::default(),
            remaps: Vec::new(),
            frame_rate: None,
            no_drop: false,
            max_frames: None,
            idle_exit: None,
            wait: None,
            stats_every: Duration::from_secs(10),
            annotated: false,
        }
    }
}

/// The output topics, resolved.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct OutputTopics {
    /// `~/tracks`.
    pub tracks: String,
    /// `~/points`.
    pub points: String,
    /// `~/markers`.
    pub markers: String,
    /// `~/image_annotated`.
    pub annotated: String,
}

struct Outputs {
    tracks: Writer,
    points: Writer,
    markers: Writer,
    annotated: Option<Annotator>,
}

/// Why a node run ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum StopReason {
    /// `max_frames` were tracked.
    MaxFrames,
    /// No frame for `idle_exit`.
    Idle,
    /// The stop flag was set (Ctrl-C).
    Stopped,
}

struct Camera {
    width: u32,
    height: u32,
    intrinsics: Intrinsics,
    distortion: Distortion,
    info: CameraInfo,
}

/// The fields of one IMU message the tracker uses.
#[derive(Debug, Clone, Copy)]
struct ImuRow {
    stamp_ns: i64,
    gyro: [f64; 3],
    accel: [f64; 3],
}

struct State<'a> {
    opts: &'a NodeOptions,
    stats: NodeStats,
    camera: Option<Camera>,
    camera_known_at: Option<Instant>,
    transforms: Vec<TransformStamped>,
    imu_frame: Option<String>,
    imu_queue: VecDeque<ImuRow>,
    imu_last: std::collections::HashMap<String, i64>,
    last_accel: [f64; 3],
    imu_source: Option<Role>,
    color_frame: Option<String>,
    tracker: Option<LiveTracker>,
    undistort: Option<Undistorter>,
    asm: Assembler,
    t0_ns: Option<i64>,
    first_stamps: Vec<i64>,
    latencies: Vec<f64>,
    stamp_latencies: Vec<f64>,
    held_logged: bool,
    depth_scale_m: f64,
}

/// The resolved output topics for a node name and namespace.
pub fn output_topics(
    node_name: &str,
    namespace: &str,
    remaps: &[String],
) -> Result<OutputTopics, Ros2Error> {
    check_node_name(node_name)?;
    let ns = check_namespace(namespace)?;
    let r = Remaps::parse(remaps, &ns, node_name)?;
    let out = |n: &str| -> Result<String, Ros2Error> { Ok(r.apply(&resolve(n, &ns, node_name)?)) };
    Ok(OutputTopics {
        tracks: out("~/tracks")?,
        points: out("~/points")?,
        markers: out("~/markers")?,
        annotated: out("~/image_annotated")?,
    })
}

fn now_ns() -> i64 {
    SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .map_or(0, |d| d.as_nanos() as i64)
}

impl State<'_> {
    fn bad(&mut self, topic: &str, kind: &str, msg: impl std::fmt::Display) {
        if self.stats.malformed(topic, kind) {
            tracing::warn!(
                "{topic}: {msg} ({kind}; counted, further ones of this kind are not logged)"
            );
        }
    }

    fn imu_extrinsics(&self) -> Option<ImuExtrinsics> {
        let input = &self.opts.config.input;
        let rotation = match input.imu_rotation {
            Some(r) => r,
            None => {
                let tree = TfTree::new(&self.transforms);
                let imu = self.imu_frame.as_deref()?;
                let color = self.color_frame.as_deref()?;
                tree.pose(imu, color)?.rotation
            }
        };
        Some(ImuExtrinsics {
            imu_to_camera: rotation,
            time_offset_s: input.time_offset_s,
            gyro_scale: [1.0; 3],
        })
    }

    fn frame_rate(&self) -> f64 {
        if let Some(r) = self.opts.frame_rate {
            return r;
        }
        let mut d: Vec<i64> = self.first_stamps.windows(2).map(|w| w[1] - w[0]).collect();
        d.sort_unstable();
        match d.get(d.len() / 2) {
            Some(&dt) if dt > 0 => 1e9 / dt as f64,
            _ => 30.0,
        }
    }

    /// Builds the tracker once the camera is known and the IMU rotation is (or evidently will not
    /// be); returns whether it exists.
    fn ensure_tracker(&mut self, now: Instant) -> Result<bool, Ros2Error> {
        if self.tracker.is_some() {
            return Ok(true);
        }
        let (Some(cam), Some(known)) = (&self.camera, self.camera_known_at) else {
            if !self.held_logged && self.asm.pending() > 0 {
                self.held_logged = true;
                tracing::warn!(
                    "frames are held until the colour camera_info arrives (intrinsics and size)"
                );
            }
            return Ok(false);
        };
        let grace = if self.opts.no_drop {
            Duration::from_secs(3)
        } else {
            Duration::from_secs(1)
        };
        let ext = self.imu_extrinsics();
        let waited = now.saturating_duration_since(known) >= grace;
        if ext.is_none() && !waited {
            return Ok(false);
        }
        if self.asm.pending() == 0 {
            return Ok(false);
        }
        if ext.is_none() && self.stats.imu_in > 0 {
            tracing::warn!(
                "IMU samples arrive but there is no IMU-to-camera rotation: /tf_static has no transform from `{}` to `{}` (frames seen: {}); state [source] imu_rotation in the config. Tracking without the IMU.",
                self.imu_frame.as_deref().unwrap_or("?"),
                self.color_frame.as_deref().unwrap_or("?"),
                TfTree::new(&self.transforms).frames()
            );
        }
        let setup = CameraSetup {
            width: cam.width,
            height: cam.height,
            intrinsics: Some(cam.intrinsics),
            imu_extrinsics: ext,
        };
        let undistort = (!cam.distortion.is_none())
            .then(|| Undistorter::new(cam.intrinsics, cam.distortion, cam.width, cam.height));
        let rate = self.frame_rate();
        let tracker = LiveTracker::new(&self.opts.config, setup, rate)?;
        let margin = ext.map(|e| ((e.time_offset_s + tracker.imu_lookahead_s()) * 1e9) as i64);
        let locates = tracker.locates();
        let o = &mut self.asm.opts;
        o.want_depth = locates;
        o.imu_margin_ns = margin.filter(|_| self.opts.no_drop || self.stats.imu_in > 0);
        o.depth_tolerance_ns = self
            .opts
            .config
            .input
            .depth_tolerance_s
            .map_or((0.5e9 / rate) as i64, |t| (t * 1e9) as i64);
        tracing::info!(
            "tracking at {rate:.1} fps: {}x{}, IMU {}, 3D points {}",
            cam.width,
            cam.height,
            if ext.is_some() { "on" } else { "off" },
            if locates { "on" } else { "off" }
        );
        self.undistort = undistort;
        self.tracker = Some(tracker);
        Ok(true)
    }

    fn track(&mut self, f: Assembled, out: &mut Outputs, color_topic: &str) {
        let Some(cam) = &self.camera else { return };
        let want = (cam.width, cam.height);
        let color = match rotrack_ros::decode_color(CDR, f.color.compressed, &f.color.bytes.0, want)
        {
            Ok(c) => c,
            Err(e) => return self.bad(color_topic, "decode", e),
        };
        let depth = match &f.depth {
            Some(d) => {
                match rotrack_ros::decode_depth(CDR, false, &d.bytes.0, want, self.depth_scale_m) {
                    Ok(d) => Some(d),
                    Err(e) => {
                        self.bad("depth", "decode", e);
                        None
                    }
                }
            }
            None => None,
        };
        let (color, depth) = match &self.undistort {
            Some(u) => (u.color(&color), depth.map(|d| u.depth(&d))),
            None => (color, depth),
        };
        if depth.is_none() {
            self.stats.without_depth += 1;
        }
        if !f.imu_complete {
            self.stats.imu_incomplete += 1;
        }
        let t0 = *self.t0_ns.get_or_insert(f.color.stamp_ns);
        let Some(tracker) = self.tracker.as_mut() else {
            return;
        };
        if tracker.camera().imu_extrinsics.is_some() {
            while let Some(s) = self.imu_queue.pop_front() {
                let sample = ImuSample {
                    t: (s.stamp_ns - t0) as f64 / 1e9,
                    gyro: s.gyro,
                    accel: s.accel,
                };
                if let Err(e) = tracker.push_imu(sample) {
                    tracing::debug!("IMU sample refused: {e}");
                }
            }
        } else {
            self.imu_queue.clear();
        }
        let detections = if self.opts.topics.detections.is_some() {
            if f.detections.is_none() {
                self.stats.detections_missing += 1;
            }
            Some(f.detections.unwrap_or_default())
        } else {
            None
        };
        let color = Arc::new(color);
        let frame = LiveFrame {
            timestamp: (f.color.stamp_ns - t0) as f64 / 1e9,
            color: Some(color.clone()),
            depth: depth.map(Arc::new),
        };
        let result = tracker.push_frame(frame, detections);
        let k = tracker.camera().intrinsics;
        let output = match result {
            Ok(o) => o,
            Err(e) => return self.bad(color_topic, "tracker", e),
        };
        let header = Header {
            seq: 0,
            stamp_ns: f.color.stamp_ns,
            frame_id: f.color.frame_id.clone(),
        };
        let write = |w: &Writer, bytes: Vec<u8>, what: &str| {
            if let Err(e) = w.write(Cdr(bytes), None) {
                tracing::warn!("cannot publish {what}: {e:?}");
            }
        };
        write(
            &out.tracks,
            tracks_message(&header, &output.tracks).encode(CDR),
            "tracks",
        );
        write(
            &out.points,
            points_message(&header, &output.tracks, k).encode(CDR),
            "points",
        );
        write(
            &out.markers,
            markers_message(&header, &output.tracks).encode(CDR),
            "markers",
        );
        if let Some(a) = out.annotated.as_mut() {
            a.publish(&header, &color, &output.tracks);
        }
        self.stats.processed += 1;
        self.latencies
            .push(f.color.arrived.elapsed().as_secs_f64() * 1e3);
        // Only when the stamps are this machine's clock (a live camera), not a replay's.
        let since_stamp = (now_ns() - f.color.stamp_ns) as f64 / 1e6;
        if (0.0..60_000.0).contains(&since_stamp) {
            self.stamp_latencies.push(since_stamp);
        }
        if let Some(s) = tracker.segment_stats() {
            self.stats.segment_requests = s.requested;
            self.stats.segment_done = s.completed;
        }
    }

    fn finish_stats(&mut self) -> NodeStats {
        let mut out = self.stats.clone();
        out.dropped += self.asm.dropped();
        out.latency_ms = Percentiles::of(&self.latencies);
        out.stamp_latency_ms = Percentiles::of(&self.stamp_latencies);
        out
    }
}

/// Runs the node until `max_frames`, `idle_exit` or `stop`; returns the counts and why it ended.
pub fn run_node(
    opts: &NodeOptions,
    stop: &AtomicBool,
) -> Result<(NodeStats, StopReason), Ros2Error> {
    let outputs = output_topics(&opts.node_name, &opts.namespace, &opts.remaps)?;
    let ns = check_namespace(&opts.namespace)?;
    let remaps = Remaps::parse(&opts.remaps, &ns, &opts.node_name)?;
    // Flags over [source] over the defaults; names resolved against the node's namespace.
    let src = &opts.config.input;
    let pick = |flag: &Option<String>, cfg: &Option<String>| flag.clone().or_else(|| cfg.clone());
    let names = TopicNames {
        color: pick(&opts.topics.color, &src.color),
        depth: pick(&opts.topics.depth, &src.depth),
        camera_info: pick(&opts.topics.camera_info, &src.color_info),
        imu: pick(&opts.topics.imu, &src.imu),
        gyro: pick(&opts.topics.gyro, &src.gyro),
        accel: pick(&opts.topics.accel, &src.accel),
        tf_static: opts.topics.tf_static.clone(),
        detections: opts.topics.detections.clone(),
    };
    let resolve_all = |n: &Option<String>| -> Result<Option<String>, Ros2Error> {
        n.as_deref()
            .map(|t| resolve(t, &ns, &opts.node_name))
            .transpose()
    };
    let names = TopicNames {
        color: resolve_all(&names.color)?,
        depth: resolve_all(&names.depth)?,
        camera_info: resolve_all(&names.camera_info)?,
        imu: resolve_all(&names.imu)?,
        gyro: resolve_all(&names.gyro)?,
        accel: resolve_all(&names.accel)?,
        tf_static: resolve_all(&names.tf_static)?,
        detections: resolve_all(&names.detections)?,
    };
    let topic_plan = plan(&names, &|t| remaps.apply(t));

    let domain = Domain::join(domain_from_env()?, Some((&opts.node_name, &opts.namespace)))?;
    let mut inputs = subscribe(&domain, &topic_plan, opts.no_drop)?;
    let qos = publisher_qos(100, false);
    let mut out = Outputs {
        tracks: domain.writer(
            &outputs.tracks,
            rotrack_ros::msgs::Detection2DArray::ROS2_TYPE,
            qos.clone(),
        )?,
        points: domain.writer(&outputs.points, Detection3DArray::ROS2_TYPE, qos.clone())?,
        markers: domain.writer(&outputs.markers, MarkerArray::ROS2_TYPE, qos.clone())?,
        annotated: match opts.annotated {
            true => Some(Annotator {
                writer: domain.writer(
                    &outputs.annotated,
                    Image::ROS2_TYPE,
                    publisher_qos(5, false),
                )?,
                painter: rotrack_viz::Painter::new(rotrack_viz::Style::default()),
                tails: Default::default(),
            }),
            false => None,
        },
    };
    tracing::info!(
        "node {}{} on domain {}: subscribed to {}; publishing {}, {}, {}",
        if ns.is_empty() { "/" } else { &ns },
        opts.node_name,
        domain.domain_id(),
        topic_plan
            .iter()
            .map(|(_, t)| t.as_str())
            .collect::<Vec<_>>()
            .join(", "),
        outputs.tracks,
        outputs.points,
        outputs.markers
    );

    let mut poll = mio::Poll::new().map_err(|e| Ros2Error::Setup(format!("poll: {e}")))?;
    for (i, input) in inputs.iter_mut().enumerate() {
        poll.registry()
            .register(&mut input.reader, mio::Token(i), mio::Interest::READABLE)
            .map_err(|e| Ros2Error::Setup(format!("poll {}: {e}", input.topic)))?;
    }
    let wait = opts.wait.unwrap_or(if opts.no_drop {
        Duration::from_secs(2)
    } else {
        Duration::from_millis(200)
    });
    let mut st = State {
        opts,
        stats: NodeStats::default(),
        camera: None,
        camera_known_at: None,
        transforms: Vec::new(),
        imu_frame: None,
        imu_queue: VecDeque::new(),
        imu_last: Default::default(),
        last_accel: [0.0; 3],
        imu_source: None,
        color_frame: None,
        tracker: None,
        undistort: None,
        asm: Assembler::new(AssembleOptions {
            depth_tolerance_ns: 16_000_000,
            wait,
            no_drop: opts.no_drop,
            want_depth: false,
            want_detections: opts.topics.detections.is_some(),
            imu_margin_ns: None,
        }),
        t0_ns: None,
        first_stamps: Vec::new(),
        latencies: Vec::new(),
        stamp_latencies: Vec::new(),
        held_logged: false,
        depth_scale_m: opts.config.input.depth_scale_m.unwrap_or(0.001),
    };
    let mut events = mio::Events::with_capacity(64);
    let mut color_topic = String::from("colour");
    let mut last_frame: Option<Instant> = None;
    let mut last_log = Instant::now();
    let reason = loop {
        if stop.load(Ordering::SeqCst) {
            break StopReason::Stopped;
        }
        let timeout = st
            .asm
            .deadline()
            .map(|d| d.saturating_duration_since(Instant::now()))
            .unwrap_or(Duration::from_millis(100))
            .min(Duration::from_millis(100));
        if let Err(e) = poll.poll(&mut events, Some(timeout)) {
            if e.kind() != std::io::ErrorKind::Interrupted {
                return Err(Ros2Error::Setup(format!("poll: {e}")));
            }
        }
        // Take everything from every reader (edge-triggered: drain fully).
        for input in &inputs {
            take_all(input, &mut st, &mut color_topic, &mut last_frame);
        }
        let now = Instant::now();
        let built = st.tracker.is_some();
        if !st.ensure_tracker(now)? {
            continue;
        }
        if !built {
            // Building took a while (models load): take what came meanwhile before choosing.
            continue;
        }
        let mut done = None;
        while let Some(f) = st.asm.next(Instant::now()) {
            st.track(f, &mut out, &color_topic);
            if opts.max_frames.is_some_and(|m| st.stats.processed >= m) {
                done = Some(StopReason::MaxFrames);
                break;
            }
            // Keep the readers drained between frames: the IMU and newer frames come in.
            for input in &inputs {
                take_all(input, &mut st, &mut color_topic, &mut last_frame);
            }
        }
        if let Some(r) = done {
            break r;
        }
        if let (Some(idle), Some(last)) = (opts.idle_exit, last_frame) {
            if last.elapsed() >= idle && st.asm.pending() == 0 {
                break StopReason::Idle;
            }
        }
        if last_log.elapsed() >= opts.stats_every {
            last_log = Instant::now();
            let s = st.finish_stats();
            tracing::info!("{}", s.line());
        }
    };
    // Let reliable subscribers receive the last outputs.
    let linger = Duration::from_secs(if opts.no_drop { 10 } else { 2 });
    let annotated = out.annotated.as_ref().map(|a| &a.writer);
    for w in [&out.tracks, &out.points, &out.markers]
        .into_iter()
        .chain(annotated)
    {
        let _ = w.wait_for_acknowledgments(linger);
    }
    Ok((st.finish_stats(), reason))
}

fn take_all(
    input: &Input,
    st: &mut State<'_>,
    color_topic: &mut String,
    last_frame: &mut Option<Instant>,
) {
    input.reader.drain_read_notifications();
    loop {
        match input.reader.try_take_one() {
            Ok(Some(s)) => {
                let now = Instant::now();
                let bytes = s.into_value();
                if matches!(input.role, Role::Color | Role::ColorCompressed) {
                    *last_frame = Some(now);
                    if color_topic.as_str() != input.topic {
                        *color_topic = input.topic.clone();
                    }
                    if st.color_frame.is_none() {
                        if let Ok(h) = header_of(input.role, &bytes) {
                            st.color_frame = Some(h.frame_id);
                        }
                    }
                }
                st.on_message(input.role, &input.topic, bytes, now);
            }
            Ok(None) => break,
            Err(e) => {
                st.bad(&input.topic, "dds", format!("cannot take a sample: {e:?}"));
                break;
            }
        }
    }
}

fn header_of(role: Role, b: &Cdr) -> Result<Header, rotrack_ros::msgs::MsgError> {
    if role == Role::ColorCompressed {
        CompressedImage::decode(CDR, &b.0).map(|m| m.header)
    } else {
        Image::decode(CDR, &b.0).map(|m| m.header)
    }
}
