//! Per-frame cost of the `gyroflow` compensator on a simulated 640x480 `shaky` sequence (30 frames,
//! 200 Hz gyro, the simulator's detections), frames decoded beforehand. Each sample primes a fresh
//! compensator with frame k-1 (untimed) and times the estimate for frame k. Before the divan table
//! it prints the thread CPU time per frame over the whole sequence on one rayon thread.
//! Run: `cargo bench -p rotrack-motion-gyroflow --bench bench_gyroflow`.

use rotrack_testkit::eval;

use std::path::Path;
use std::sync::OnceLock;

use rotrack_core::gyro::WarpModel;
use rotrack_core::{Detection, Frame, MotionCompensator, MotionInput};
use rotrack_motion_gyroflow::{GyroflowConfig, GyroflowMotion};

struct Seq {
    frames: Vec<Frame>,
    dets: Vec<Vec<Detection>>,
}

fn seq() -> &'static Seq {
    static SEQ: OnceLock<Seq> = OnceLock::new();
    SEQ.get_or_init(|| {
        let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
        let sc =
            rotrack_sim::Scenario::load(&root.join("configs/sim/shaky.toml")).expect("scenario");
        let dir = std::env::temp_dir().join("bench-gyroflow-shaky-1");
        if !dir.join("gt/warps.txt").is_file() {
            rotrack_sim::generate(
                &sc,
                1,
                &dir,
                &rotrack_sim::Options {
                    frames: Some(30),
                    progress: false,
                },
            )
            .expect("simulate");
        }
        let mut src = rotrack_io::open_sequence(&dir).expect("open");
        let mut frames = Vec::new();
        while let Some(f) = src.next_frame(true) {
            let mut f = f.expect("frame");
            f.depth = None;
            frames.push(f);
        }
        let dets =
            rotrack_io::mot::read_detections(&dir.join("det/det.txt"), Some(frames.len() as u32))
                .expect("det.txt");
        Seq { frames, dets }
    })
}

fn make(model: WarpModel, online: bool) -> GyroflowMotion {
    let mut cfg = GyroflowConfig {
        gyro: rotrack_core::gyro::GyroModelConfig {
            model,
            ..Default::default()
        },
        ..Default::default()
    };
    cfg.online.enabled = online;
    GyroflowMotion::new(cfg).expect("config")
}

fn input(s: &Seq, k: usize) -> MotionInput<'_> {
    MotionInput {
        frame: &s.frames[k],
        detections: &s.dets[k],
    }
}

fn cpu_report(name: &str, mut comp: GyroflowMotion) {
    let s = seq();
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .expect("pool");
    pool.install(|| {
        comp.estimate(&input(s, 0)).expect("estimate");
        let Some(t0) = eval::thread_cpu_ns() else {
            eprintln!("{name}: thread CPU time unavailable");
            return;
        };
        for k in 1..s.frames.len() {
            comp.estimate(&input(s, k)).expect("estimate");
        }
        let t1 = eval::thread_cpu_ns().unwrap_or(t0);
        let n = (s.frames.len() - 1) as f64;
        eprintln!(
            "{name}: {:.3} ms of one thread's CPU time per frame (shaky seed 1, 640x480, {} frames, {} fallbacks)",
            (t1 - t0) as f64 / 1e6 / n,
            s.frames.len() - 1,
            comp.fallbacks()
        );
    });
}

fn bench(b: divan::Bencher, model: WarpModel, online: bool) {
    let s = seq();
    let mut k = 0;
    b.with_inputs(|| {
        k = k % (s.frames.len() - 1) + 1;
        let mut comp = make(model, online);
        comp.estimate(&input(s, k - 1)).expect("estimate");
        (comp, k)
    })
    .bench_local_values(|(mut comp, k)| comp.estimate(&input(s, k)).expect("estimate"));
}

#[divan::bench]
fn rotation_640x480(b: divan::Bencher) {
    bench(b, WarpModel::Rotation, false);
}

#[divan::bench]
fn paper_640x480(b: divan::Bencher) {
    bench(b, WarpModel::Paper, false);
}

#[divan::bench]
fn rotation_online_640x480(b: divan::Bencher) {
    bench(b, WarpModel::Rotation, true);
}

fn main() {
    cpu_report("gyroflow rotation", make(WarpModel::Rotation, false));
    cpu_report("gyroflow paper", make(WarpModel::Paper, false));
    cpu_report(
        "gyroflow rotation + online",
        make(WarpModel::Rotation, true),
    );
    divan::main();
}
