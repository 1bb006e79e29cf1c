//! Latency over DDS, on loopback, in one process with the node (so node, camera and subscriber
//! share the machine's cores as they would on a robot):
//!
//! 1. `image`: the cost of DDS itself: 640x480 `rgb8` `sensor_msgs/Image`s published at the frame
//!    rate by one participant, received by another; latency is receive time minus the header stamp
//!    (set at publish).
//! 2. `node` (with `--config`): a sequence folder replayed in real time as a RealSense would
//!    publish it (colour, aligned depth, camera_info, IMU, /tf_static; stamps = the wall clock), to
//!    [`rotrack_ros2::run_node`] in its default mode (best effort, newest frame wins); latency is
//!    the receive time of `~/tracks` minus the image stamp, and frames without a tracks message are
//!    dropped.
//!
//! ```text
//! cargo run --release -p rotrack-ros2 --example dds_latency -- --sequence <sim folder> \
//!     --config configs/rotrack-full.toml [--frames 300] [--json out.json]
//! ```
//! Set `ROS_DOMAIN_ID` to keep it apart from other DDS traffic.

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant, SystemTime, UNIX_EPOCH};

use anyhow::{bail, Context, Result};
use clap::Parser;
use rotrack_pipeline::PipelineConfig;
use rotrack_ros::msgs::{
    CameraInfo, Detection2DArray, Header, Image, Imu, RosMessage, TfMessage, Transform,
    TransformStamped,
};
use rotrack_ros::Serialization;
use rotrack_ros2::dds::{domain_from_env, publisher_qos, subscription_qos, Cdr, Domain};
use rotrack_ros2::stats::Percentiles;
use rotrack_ros2::{NodeOptions, NodeStats};

#[derive(Parser, Debug)]
struct Args {
    /// An RGB-D + IMU sequence folder (e.g. from `rotrack sim`).
    #[arg(long)]
    sequence: std::path::PathBuf,
    /// The tracker config for the node part (skipped without).
    #[arg(long)]
    config: Option<std::path::PathBuf>,
    /// Frames to replay.
    #[arg(long, default_value_t = 300)]
    frames: usize,
    /// Frames at the start not counted (the node loads its models when the first camera_info
    /// comes; those frames queue up and are dropped for newer ones).
    #[arg(long, default_value_t = 60)]
    warmup: usize,
    /// Write the figures as JSON here.
    #[arg(long)]
    json: Option<std::path::PathBuf>,
}

const CDR: Serialization = Serialization::Cdr;

fn now_ns() -> i64 {
    SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .map_or(0, |d| d.as_nanos() as i64)
}

struct Recorded {
    t: f64,
    color: Arc<rotrack_core::ColorImage>,
    depth: Option<Arc<rotrack_core::DepthImage>>,
}

fn image_msg<'a>(
    stamp_ns: i64,
    frame: &str,
    w: u32,
    h: u32,
    enc: &str,
    step: u32,
    data: &'a [u8],
) -> Image<'a> {
    Image {
        header: Header {
            seq: 0,
            stamp_ns,
            frame_id: frame.into(),
        },
        height: h,
        width: w,
        encoding: enc.into(),
        is_bigendian: false,
        step,
        data,
    }
}

/// Receives `topic` and records (stamp, receive time) of each message's header.
fn receiver(
    domain: &Domain,
    topic: &str,
    ty: &str,
    stop: Arc<AtomicBool>,
) -> Result<std::thread::JoinHandle<Vec<(i64, i64)>>> {
    let reader = domain.reader(topic, ty, subscription_qos(false, false))?;
    Ok(std::thread::spawn(move || {
        let mut got = Vec::new();
        while !stop.load(Ordering::SeqCst) {
            reader.drain_read_notifications();
            let mut any = false;
            while let Ok(Some(s)) = reader.try_take_one() {
                let at = now_ns();
                if let Ok(stamp) = rotrack_ros::msgs::header_stamp_ns(CDR, &s.into_value().0) {
                    got.push((stamp, at));
                }
                any = true;
            }
            if !any {
                std::thread::sleep(Duration::from_micros(200));
            }
        }
        got
    }))
}

fn main() -> Result<()> {
    let args = Args::parse();
    tracing_subscriber::fmt()
        .with_env_filter("warn")
        .with_writer(std::io::stderr)
        .init();
    rotrack::link();
    let mut src = rotrack_io::open_sequence(&args.sequence)
        .with_context(|| format!("opening {}", args.sequence.display()))?;
    let rate = src.info().frame_rate;
    let mut frames = Vec::new();
    let mut imu: Vec<rotrack_core::ImuSample> = Vec::new();
    let mut first: Option<rotrack_core::Frame> = None;
    while let Some(f) = src.next_frame(true) {
        let f = f?;
        for s in f.imu.iter() {
            if imu.last().is_none_or(|l| s.t > l.t) {
                imu.push(*s);
            }
        }
        frames.push(Recorded {
            t: f.timestamp,
            color: f.color.clone().context("no colour")?,
            depth: f.depth.clone(),
        });
        first.get_or_insert(f);
        if frames.len() >= args.frames {
            break;
        }
    }
    let Some(first) = first else {
        bail!("no frames")
    };
    let (w, h) = (first.width, first.height);
    let domain_id = domain_from_env()?;
    let mut report = serde_json::Map::new();
    report.insert("frames".into(), frames.len().into());
    report.insert("size".into(), format!("{w}x{h}").into());

    // 1. DDS alone.
    {
        let a = Domain::join(domain_id, None)?;
        let b = Domain::join(domain_id, None)?;
        let stop = Arc::new(AtomicBool::new(false));
        let rx = receiver(&b, "/bench/image", Image::ROS2_TYPE, stop.clone())?;
        let wr = a.writer("/bench/image", Image::ROS2_TYPE, publisher_qos(10, false))?;
        std::thread::sleep(Duration::from_secs(2));
        let start = Instant::now();
        for (i, f) in frames.iter().enumerate() {
            let due = start + Duration::from_secs_f64(i as f64 / rate);
            if let Some(d) = due.checked_duration_since(Instant::now()) {
                std::thread::sleep(d);
            }
            let m = image_msg(now_ns(), "cam", w, h, "rgb8", w * 3, &f.color.data);
            let _ = wr.write(Cdr(m.encode(CDR)), None);
        }
        std::thread::sleep(Duration::from_millis(500));
        stop.store(true, Ordering::SeqCst);
        let got = rx.join().expect("receiver");
        let ms: Vec<f64> = got.iter().map(|(s, r)| (r - s) as f64 / 1e6).collect();
        let p = Percentiles::of(&ms);
        println!(
            "DDS image {w}x{h} rgb8 at {rate:.0} fps: {} of {} received, publish -> receive p50 {:.2} ms, p99 {:.2} ms, max {:.2} ms",
            got.len(), frames.len(), p.p50, p.p99, p.max
        );
        report.insert("image".into(), serde_json::json!({"sent": frames.len(), "received": got.len(), "p50_ms": p.p50, "p99_ms": p.p99, "max_ms": p.max}));
    }

    // 2. The node.
    if let Some(config) = &args.config {
        let cfg = PipelineConfig::from_file(config)?;
        let stop = Arc::new(AtomicBool::new(false));
        let mut o = NodeOptions::new(cfg);
        o.idle_exit = Some(Duration::from_secs(3));
        o.stats_every = Duration::from_secs(3600);
        let node_stats: Arc<Mutex<Option<NodeStats>>> = Arc::default();
        let (ns, st) = (node_stats.clone(), stop.clone());
        let node = std::thread::spawn(move || match rotrack_ros2::run_node(&o, &st) {
            Ok((s, _)) => *ns.lock().unwrap() = Some(s),
            Err(e) => eprintln!("node: {e}"),
        });
        let cam = Domain::join(domain_id, None)?;
        let sub = Domain::join(domain_id, None)?;
        let rx_stop = Arc::new(AtomicBool::new(false));
        let rx = receiver(
            &sub,
            "/rotrack/tracks",
            Detection2DArray::ROS2_TYPE,
            rx_stop.clone(),
        )?;
        let color_w = cam.writer(
            "/camera/color/image_raw",
            Image::ROS2_TYPE,
            publisher_qos(10, false),
        )?;
        let depth_w = cam.writer(
            "/camera/aligned_depth_to_color/image_raw",
            Image::ROS2_TYPE,
            publisher_qos(10, false),
        )?;
        let info_w = cam.writer(
            "/camera/color/camera_info",
            CameraInfo::ROS2_TYPE,
            publisher_qos(10, false),
        )?;
        let imu_w = cam.writer("/camera/imu", Imu::ROS2_TYPE, publisher_qos(100, false))?;
        let tf_w = cam.writer("/tf_static", TfMessage::ROS2_TYPE, publisher_qos(1, true))?;
        std::thread::sleep(Duration::from_secs(2));
        let k = first.intrinsics.context("the sequence has no intrinsics")?;
        let ext = first.imu_extrinsics.context("the sequence has no IMU")?;
        let wall0 = now_ns() + 200_000_000;
        let stamp = |t: f64| wall0 + (t * 1e9).round() as i64;
        let header = |t: f64, frame: &str| Header {
            seq: 0,
            stamp_ns: stamp(t),
            frame_id: frame.into(),
        };
        let tf = TfMessage {
            transforms: vec![TransformStamped {
                header: header(0.0, "camera_color_optical_frame"),
                child_frame_id: "camera_imu_optical_frame".into(),
                transform: Transform {
                    translation: [0.0; 3],
                    rotation: rotrack_ros::rotation_to_quaternion(&ext.imu_to_camera),
                },
            }],
        };
        let _ = tf_w.write(Cdr(tf.encode(CDR)), None);
        let info =
            rotrack_ros::pinhole_camera_info(header(0.0, "camera_color_optical_frame"), &k, w, h);
        let start = Instant::now() + Duration::from_millis(200);
        let mut next_imu = 0;
        let t_first = frames[0].t;
        let mut published = Vec::new();
        for f in &frames {
            let rel = f.t - t_first;
            // The IMU samples up to this frame, each at its own time.
            while next_imu < imu.len() && imu[next_imu].t - t_first <= rel + ext.time_offset_s {
                let s = imu[next_imu];
                let due = start + Duration::from_secs_f64((s.t - t_first).max(0.0));
                if let Some(d) = due.checked_duration_since(Instant::now()) {
                    std::thread::sleep(d);
                }
                let m = Imu {
                    header: header(s.t - t_first, "camera_imu_optical_frame"),
                    orientation_covariance: [-1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
                    angular_velocity: s.gyro,
                    linear_acceleration: s.accel,
                    ..Default::default()
                };
                let _ = imu_w.write(Cdr(m.encode(CDR)), None);
                next_imu += 1;
            }
            let due = start + Duration::from_secs_f64(rel);
            if let Some(d) = due.checked_duration_since(Instant::now()) {
                std::thread::sleep(d);
            }
            let mut info = info.clone();
            info.header = header(rel, "camera_color_optical_frame");
            let _ = info_w.write(Cdr(info.encode(CDR)), None);
            let c = image_msg(
                stamp(rel),
                "camera_color_optical_frame",
                w,
                h,
                "rgb8",
                w * 3,
                &f.color.data,
            );
            let _ = color_w.write(Cdr(c.encode(CDR)), None);
            if let Some(d) = &f.depth {
                let bytes: Vec<u8> = d
                    .data
                    .iter()
                    .flat_map(|v| {
                        // millimetres, as realsense-ros publishes 16UC1
                        let mm = (*v as f64 * d.scale_m * 1000.0).round().min(65535.0) as u16;
                        mm.to_le_bytes()
                    })
                    .collect();
                let m = image_msg(
                    stamp(rel),
                    "camera_color_optical_frame",
                    w,
                    h,
                    "16UC1",
                    w * 2,
                    &bytes,
                );
                let _ = depth_w.write(Cdr(m.encode(CDR)), None);
            }
            published.push(stamp(rel));
        }
        node.join().expect("node thread");
        rx_stop.store(true, Ordering::SeqCst);
        let got = rx.join().expect("receiver");
        // Steady state: the frames after the warm-up.
        let counted: std::collections::HashSet<i64> =
            published.iter().skip(args.warmup).copied().collect();
        let steady: Vec<&(i64, i64)> = got.iter().filter(|(s, _)| counted.contains(s)).collect();
        let ms: Vec<f64> = steady.iter().map(|(s, r)| (r - s) as f64 / 1e6).collect();
        let p = Percentiles::of(&ms);
        let s = node_stats.lock().unwrap().clone().unwrap_or_default();
        let warm_got = got.len() - steady.len();
        println!(
            "node ({}): {} frames published at {rate:.0} fps; after the {} warm-up frames ({} tracked): {} of {} tracked ({} dropped), image stamp -> tracks received p50 {:.1} ms, p99 {:.1} ms, max {:.1} ms; node totals: {}",
            config.display(), published.len(), args.warmup.min(published.len()), warm_got, steady.len(), counted.len(),
            counted.len() - steady.len(), p.p50, p.p99, p.max, s.line()
        );
        report.insert("node".into(), serde_json::json!({
            "config": config.display().to_string(), "published": published.len(), "warmup": args.warmup,
            "steady_frames": counted.len(), "steady_tracked": steady.len(), "steady_dropped": counted.len() - steady.len(),
            "p50_ms": p.p50, "p99_ms": p.p99, "max_ms": p.max, "stats": s}));
    }
    if let Some(p) = &args.json {
        std::fs::write(p, serde_json::to_string_pretty(&report)? + "\n")?;
    }
    Ok(())
}
