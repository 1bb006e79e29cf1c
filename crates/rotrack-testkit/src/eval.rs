//! Scoring a motion compensator against true warps on an image sequence: the harness of the
//! accuracy tests and benchmarks of the image CMC plugins (`motion-ecc`, `motion-orb`,
//! `motion-sof`), of `motion-gyroflow` and of rotrack-imgproc's benchmarks.
//!
//! Test and benchmark code only: it lives in the dev-only test kit, which those crates take as a
//! dev-dependency.

use std::path::{Path, PathBuf};
use std::sync::Arc;

use rotrack_core::{
    Affine2, BBox, ColorImage, Detection, Error, Frame, MotionCompensator, MotionInput, Result,
    Warp,
};

/// Reads a BoT-SORT GMC file (`index h00 h01 h02 h10 h11 h12` per line), naming file and line on errors.
pub fn read_gmc(path: &Path) -> Result<Vec<Affine2>> {
    let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, e))?;
    let mut out = Vec::new();
    for (i, line) in text.lines().enumerate() {
        if line.trim().is_empty() {
            continue;
        }
        let v: Vec<f64> = line
            .split_whitespace()
            .skip(1)
            .map(str::parse)
            .collect::<std::result::Result<_, _>>()
            .map_err(|e| Error::parse(path, i + 1, format!("bad coefficient: {e}")))?;
        if v.len() != 6 {
            return Err(Error::parse(
                path,
                i + 1,
                format!("expected 6 coefficients, found {}", v.len()),
            ));
        }
        out.push(Affine2::new([v[0], v[1], v[2], v[3], v[4], v[5]]));
    }
    Ok(out)
}

/// A MOTChallenge-layout sequence with true warps, loaded into memory.
pub struct WarpSequence {
    /// The frames' colour images, frame 1 first.
    pub images: Vec<Arc<ColorImage>>,
    /// The detections of each frame (`det/det.txt`; empty lists when the file is absent).
    pub detections: Vec<Vec<Detection>>,
    /// The true warp from frame k-1 to frame k (index 0 is the identity).
    pub truth: Vec<Affine2>,
}

impl WarpSequence {
    /// Loads `img1/NNNNNN.jpg`, `det/det.txt` and `gmc_gt.txt` of `dir`.
    pub fn load(dir: &Path) -> Result<Self> {
        let truth = read_gmc(&dir.join("gmc_gt.txt"))?;
        let det = dir.join("det/det.txt");
        let detections = if det.is_file() {
            rotrack_mot::rows::read_detections(&det, Some(truth.len() as u32))?
        } else {
            vec![Vec::new(); truth.len()]
        };
        let images = (1..=truth.len())
            .map(|i| {
                rotrack_mot::images::load_color(&dir.join(format!("img1/{i:06}.jpg"))).map(Arc::new)
            })
            .collect::<Result<Vec<_>>>()?;
        Ok(WarpSequence {
            images,
            detections,
            truth,
        })
    }

    /// The frame `k` (0-based) as the pipeline would hand it to a motion compensator.
    pub fn frame(&self, k: usize) -> Frame {
        let img = &self.images[k];
        Frame {
            index: k as u32 + 1,
            timestamp: k as f64 / 30.0,
            width: img.width,
            height: img.height,
            color: Some(img.clone()),
            ..Default::default()
        }
    }

    /// Runs `comp` over every frame and returns the per-frame errors (frames 2..): the mean distance
    /// between the estimated and the true warp on the corners and the centre, full resolution.
    /// A first frame that is not the identity, or a homography, is an error.
    pub fn errors(&self, comp: &mut dyn MotionCompensator) -> Result<Vec<f64>> {
        let mut errors = Vec::with_capacity(self.truth.len());
        for (k, truth) in self.truth.iter().enumerate() {
            let frame = self.frame(k);
            let warp = comp.estimate(&MotionInput {
                frame: &frame,
                detections: &self.detections[k],
            })?;
            let Warp::Affine(a) = warp else {
                return Err(Error::frame(frame.index, "expected an affine warp"));
            };
            if k == 0 {
                if a != Affine2::IDENTITY {
                    return Err(Error::frame(1, "the first frame must give the identity"));
                }
                continue;
            }
            errors.push(a.mean_corner_distance(truth, frame.width as f64, frame.height as f64));
        }
        Ok(errors)
    }
}

/// CPU time consumed so far by the calling thread, nanoseconds (Linux `clock_gettime` with
/// `CLOCK_THREAD_CPUTIME_ID`; `None` elsewhere). Unlike wall time it does not count time spent
/// waiting for a core, so it stays meaningful on a loaded machine.
///
/// Not `/proc/thread-self/schedstat`, which this used to read: some kernels (7.x seen) do not bring
/// a running thread's total up to date when the file is read, only at ticks and switches, so two
/// reads a millisecond apart could differ by 0 or by several milliseconds.
pub fn thread_cpu_ns() -> Option<u64> {
    #[cfg(target_os = "linux")]
    {
        #[repr(C)]
        struct Timespec {
            tv_sec: std::ffi::c_long,
            tv_nsec: std::ffi::c_long,
        }
        extern "C" {
            fn clock_gettime(clock: std::ffi::c_int, ts: *mut Timespec) -> std::ffi::c_int;
        }
        const CLOCK_THREAD_CPUTIME_ID: std::ffi::c_int = 3;
        let mut ts = Timespec {
            tv_sec: 0,
            tv_nsec: 0,
        };
        // SAFETY: `clock_gettime` (the C library std links) writes one `struct timespec`, which
        // `Timespec` lays out on Linux, through a valid pointer.
        let rc = unsafe { clock_gettime(CLOCK_THREAD_CPUTIME_ID, &mut ts) };
        (rc == 0).then(|| ts.tv_sec as u64 * 1_000_000_000 + ts.tv_nsec as u64)
    }
    #[cfg(not(target_os = "linux"))]
    {
        None
    }
}

impl WarpSequence {
    /// Runs `comp` over the sequence on the calling thread and returns its CPU milliseconds per
    /// estimated frame (frames 2..), `None` where thread CPU time is unavailable.
    pub fn cpu_ms_per_frame(&self, comp: &mut dyn MotionCompensator) -> Result<Option<f64>> {
        let frames: Vec<Frame> = (0..self.images.len()).map(|k| self.frame(k)).collect();
        comp.estimate(&MotionInput {
            frame: &frames[0],
            detections: &self.detections[0],
        })?;
        let Some(start) = thread_cpu_ns() else {
            return Ok(None);
        };
        for (k, frame) in frames.iter().enumerate().skip(1) {
            comp.estimate(&MotionInput {
                frame,
                detections: &self.detections[k],
            })?;
        }
        let Some(end) = thread_cpu_ns() else {
            return Ok(None);
        };
        Ok(Some(
            (end - start) as f64 / 1e6 / (frames.len() - 1).max(1) as f64,
        ))
    }
}

/// `(mean, median, max)` of a non-empty slice.
pub fn summary(values: &[f64]) -> (f64, f64, f64) {
    let mut s = values.to_vec();
    s.sort_by(f64::total_cmp);
    let mean = s.iter().sum::<f64>() / s.len().max(1) as f64;
    (
        mean,
        s.get(s.len() / 2).copied().unwrap_or(f64::NAN),
        s.last().copied().unwrap_or(f64::NAN),
    )
}

/// The benchmark sequence SYNTH-640 (640x480), `None` after a `SKIP` line naming `what` when the
/// shared data is absent.
fn synth_640(what: &str) -> Option<WarpSequence> {
    let shared = crate::shared_or_skip(what)?;
    Some(WarpSequence::load(&shared.join("testdata/synth/SYNTH-640")).expect("SYNTH-640 loads"))
}

/// Prints the thread CPU time per frame of the compensator `make` builds, over SYNTH-640 on one
/// thread: a figure that a loaded machine inflates far less than wall time. `name` is the plugin's
/// kind (`bench_<name>` names the benchmark in the skip line).
pub fn cpu_time_report<C: MotionCompensator>(name: &str, make: impl FnOnce() -> C) {
    let Some(seq) = synth_640(&format!("bench_{name} CPU time")) else {
        return;
    };
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .expect("thread pool");
    let mut comp = make();
    match pool
        .install(|| seq.cpu_ms_per_frame(&mut comp))
        .expect("estimate")
    {
        Some(ms) => {
            eprintln!(
                "{name}: {ms:.2} ms of one thread's CPU time per frame (SYNTH-640, 59 frames)"
            )
        }
        None => eprintln!("{name}: thread CPU time unavailable on this system"),
    }
}

/// The body of a plugin's per-frame divan benchmark on SYNTH-640, images decoded beforehand: each
/// sample primes a fresh compensator from `make` with frame k-1 (untimed) and times the estimate
/// for frame k, k = 2..=60 in turn.
pub fn bench_frame<C: MotionCompensator>(
    b: divan::Bencher,
    name: &str,
    mut make: impl FnMut() -> C,
) {
    let Some(seq) = synth_640(&format!("bench_{name}")) else {
        return;
    };
    let frames: Vec<_> = (0..seq.images.len()).map(|k| seq.frame(k)).collect();
    let mut k = 0;
    b.with_inputs(|| {
        k = k % (frames.len() - 1) + 1;
        let mut comp = make();
        comp.estimate(&MotionInput {
            frame: &frames[k - 1],
            detections: &seq.detections[k - 1],
        })
        .expect("estimate");
        (comp, k)
    })
    .bench_local_values(|(mut comp, k)| {
        comp.estimate(&MotionInput {
            frame: &frames[k],
            detections: &seq.detections[k],
        })
        .expect("estimate")
    });
}

/// Asserts the config conventions of a CMC plugin: an unknown key is rejected with its name, the
/// fields `bad` parse but `new` rejects them, the defaults round-trip and `downscale` defaults to 2.
pub fn assert_config_conventions<C, T, E>(bad: &str, new: impl Fn(C) -> std::result::Result<T, E>)
where
    C: serde::de::DeserializeOwned + serde::Serialize + Default + PartialEq + std::fmt::Debug,
{
    use rotrack_core::registry::{defaults_of, parse_config, parse_toml};
    let t = parse_toml("bogus = 1", "test").unwrap();
    let e = parse_config::<C>(&t).unwrap_err().to_string();
    assert!(e.contains("bogus"), "{e}");
    let t = parse_toml(bad, "test").unwrap();
    let cfg: C = parse_config(&t).unwrap();
    assert!(new(cfg).is_err());
    let defaults = defaults_of::<C>();
    assert_eq!(
        defaults.get("downscale").and_then(|v| v.as_integer()),
        Some(2)
    );
    let back: C = parse_config(&defaults).unwrap();
    assert_eq!(back, C::default());
}

/// Config values a mutation may give a key: edges of the plugins' ranges, huge and negative
/// integers, NaN, infinities and values of the wrong type.
const MUTATED_VALUES: &[&str] = &[
    "0",
    "1",
    "2",
    "3",
    "4",
    "5",
    "7",
    "8",
    "9",
    "15",
    "16",
    "31",
    "32",
    "33",
    "100",
    "101",
    "102",
    "255",
    "256",
    "257",
    "1000",
    "1001",
    "20000",
    "20001",
    "100000",
    "100001",
    "1000000000",
    "9223372036854775807",
    "-9223372036854775808",
    "-1",
    "-2",
    "0.0",
    "-0.0",
    "1e-300",
    "0.01",
    "0.4",
    "0.5",
    "0.99",
    "1.0",
    "1.5",
    "-1.0",
    "2.5",
    "10.0",
    "1000.0",
    "1e6",
    "1e7",
    "1e300",
    "-1e300",
    "nan",
    "-nan",
    "inf",
    "-inf",
    "\"x\"",
    "true",
    "[]",
];

/// A mutated value: one of [`MUTATED_VALUES`], a random integer or real of random magnitude, or
/// a value near the key's default (`default`, when it is a number), which is usually in range.
fn mutated_value(rng: &mut rotrack_imgproc::SplitMix64, default: Option<f64>) -> String {
    match (rng.below(5), default) {
        (0, _) => {
            let magnitude = 10f64.powi(rng.below(12) as i32);
            format!("{}", (rng.unit() * magnitude) as i64 - rng.below(2) as i64)
        }
        (1, _) => format!(
            "{:e}",
            (rng.unit() - 0.25) * 10f64.powi(rng.below(20) as i32 - 8)
        ),
        (2 | 3, Some(d)) if d.fract() == 0.0 => format!("{}", rng.below(2 * d as usize + 3)),
        (2 | 3, Some(d)) => format!("{:e}", d * 2.0 * rng.unit()),
        _ => MUTATED_VALUES[rng.below(MUTATED_VALUES.len())].to_string(),
    }
}

/// A small textured colour frame (64x48) moved by `shift` pixels.
fn small_frame(index: u32, shift: (f64, f64)) -> Frame {
    let (w, h) = (64u32, 48u32);
    let mut data = Vec::with_capacity(w as usize * h as usize * 3);
    for y in 0..h {
        for x in 0..w {
            let v = texture(x as f64 * 4.0 - shift.0, y as f64 * 4.0 - shift.1).clamp(0.0, 255.0);
            data.extend_from_slice(&[v as u8; 3]);
        }
    }
    Frame {
        index,
        timestamp: index as f64 / 30.0,
        width: w,
        height: h,
        color: Some(Arc::new(ColorImage {
            width: w,
            height: h,
            data,
        })),
        ..Default::default()
    }
}

/// Builds the registered motion compensator `kind` through the registry (as a pipeline does)
/// from `mutations` configs, each with one or two of its keys set to a mutated value (fixed seed,
/// so a failure reproduces), and runs every one that builds over three small frames. A build must
/// give a compensator or a config error naming the table (`motion`) and the kind, and a range
/// error must name a mutated key; nothing may panic. Returns `(built, refused)`.
/// Builds `motion = { kind = "<kind>", <fields> }` through the registry for each case
/// `(fields, key, value, range)` and checks that it is refused with an error naming the table, the
/// kind, the file, `` `key` = value `` and the range.
pub fn assert_out_of_range_refused(kind: &str, cases: &[(&str, &str, &str, &str)]) {
    for (fields, key, value, range) in cases {
        let t = rotrack_core::registry::parse_toml(&format!("kind = \"{kind}\"\n{fields}"), "t")
            .expect("test fields parse");
        let ctx = rotrack_core::registry::BuildContext::new("cfg.toml");
        let e = match ctx.build::<dyn MotionCompensator>(&t, "motion") {
            Ok(_) => panic!("`{fields}` was accepted"),
            Err(e) => e.to_string(),
        };
        let kind = format!("`{kind}`");
        let named = format!("`{key}` = {value} ");
        for part in ["motion", kind.as_str(), "cfg.toml", named.as_str(), range] {
            assert!(e.contains(part), "`{fields}`: {e} lacks {part}");
        }
    }
}

pub fn assert_mutated_configs_never_panic(kind: &str, mutations: usize) -> (usize, usize) {
    use rotrack_core::registry::{factories, parse_toml, BuildContext};
    use std::panic::{catch_unwind, AssertUnwindSafe};
    let factory = factories()
        .into_iter()
        .find(|f| f.role == "motion" && f.kind == kind)
        .unwrap_or_else(|| panic!("motion kind `{kind}` is not registered"));
    // Each key with its default when it is a number (integers as whole reals).
    let keys: Vec<(String, Option<f64>)> = (factory.defaults)()
        .iter()
        .map(|(k, v)| {
            let d = v.as_integer().map(|i| i as f64).or(v.as_float());
            (
                k.clone(),
                d.filter(|d| d.is_finite() && *d >= 0.0 && *d < 1e6),
            )
        })
        .collect();
    let frames = [
        small_frame(1, (0.0, 0.0)),
        small_frame(2, (1.5, -0.5)),
        small_frame(3, (3.0, -1.0)),
    ];
    let detections = [Detection::new(BBox::new(20.0, 10.0, 34.0, 40.0), 0.9)];
    let ctx = BuildContext::new("mutated.toml");
    let mut rng = rotrack_imgproc::SplitMix64::new(0x5EED ^ kind.len() as u64);
    let (mut built, mut refused) = (0, 0);
    for _ in 0..mutations {
        let mut text = format!("kind = \"{kind}\"\n");
        let mut mutated: Vec<&str> = Vec::new();
        for _ in 0..1 + usize::from(rng.below(10) < 3) {
            let (key, default) = &keys[rng.below(keys.len())];
            let key = key.as_str();
            if !mutated.contains(&key) {
                text.push_str(&format!("{key} = {}\n", mutated_value(&mut rng, *default)));
                mutated.push(key);
            }
        }
        let table = parse_toml(&text, "mutated.toml")
            .unwrap_or_else(|e| panic!("the test wrote invalid TOML\n{text}{e}"));
        let outcome = catch_unwind(AssertUnwindSafe(|| {
            let mut comp = ctx.build::<dyn MotionCompensator>(&table, "motion")?;
            for frame in &frames {
                comp.estimate(&MotionInput {
                    frame,
                    detections: &detections,
                })
                .unwrap_or_else(|e| panic!("a built compensator failed on a frame: {e}"));
            }
            Ok::<_, Error>(())
        }));
        match outcome {
            Ok(Ok(())) => built += 1,
            Ok(Err(e)) => {
                let e = e.to_string();
                assert!(
                    e.contains("motion") && e.contains(kind) && e.contains("mutated.toml"),
                    "{text}{e}"
                );
                if e.contains("out of range") {
                    assert!(
                        mutated.iter().any(|k| e.contains(&format!("`{k}`"))),
                        "{text}{e}"
                    );
                }
                refused += 1;
            }
            Err(_) => panic!("motion `{kind}` config\n{text}panicked"),
        }
    }
    (built, refused)
}

// ---- A synthetic HD frame pair with a known shift ----

/// A value in `[0, 1)` hashed from a lattice point.
fn lattice(ix: i64, iy: i64, seed: u64) -> f64 {
    let mut z = (ix as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15)
        ^ (iy as u64).wrapping_mul(0xC2B2_AE3D_27D4_EB4F)
        ^ seed.wrapping_mul(0x1656_67B1_9E37_79F9);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^= z >> 31;
    (z >> 11) as f64 / (1u64 << 53) as f64
}

/// Smooth value noise of the given period (pixels), in `[0, 1)`.
fn value_noise(x: f64, y: f64, period: f64, seed: u64) -> f64 {
    let (u, v) = (x / period, y / period);
    let (i, j) = (u.floor(), v.floor());
    let s = |t: f64| t * t * (3.0 - 2.0 * t);
    let (fu, fv) = (s(u - i), s(v - j));
    let (i, j) = (i as i64, j as i64);
    let top = lattice(i, j, seed) * (1.0 - fu) + lattice(i + 1, j, seed) * fu;
    let bot = lattice(i, j + 1, seed) * (1.0 - fu) + lattice(i + 1, j + 1, seed) * fu;
    top * (1.0 - fv) + bot * fv
}

/// The texture's intensity (0..255) at a real position: smooth noise over four octaves plus
/// blocks with sharp edges, so every method finds corners and gradients.
fn texture(x: f64, y: f64) -> f64 {
    let smooth = 0.3 * value_noise(x, y, 64.0, 1)
        + 0.25 * value_noise(x, y, 17.0, 2)
        + 0.2 * value_noise(x, y, 7.0, 3)
        + 0.1 * value_noise(x, y, 3.0, 4);
    let block = lattice((x / 23.0).floor() as i64, (y / 19.0).floor() as i64, 5);
    255.0 * (smooth + 0.15 * block)
}

/// The shift of the synthetic HD pair: the content of the second frame lies this many pixels
/// right of and below where it lies in the first.
pub const HD_SHIFT: (f64, f64) = (6.4, -3.2);

/// A synthetic 1280x720 colour frame of a fixed texture moved by `shift` pixels.
pub fn hd_frame(shift: (f64, f64)) -> ColorImage {
    let (w, h) = (1280u32, 720u32);
    let mut data = Vec::with_capacity(w as usize * h as usize * 3);
    for y in 0..h {
        for x in 0..w {
            let v = texture(x as f64 - shift.0, y as f64 - shift.1);
            let v = v.clamp(0.0, 255.0);
            data.extend_from_slice(&[v as u8; 3]);
        }
    }
    ColorImage {
        width: w,
        height: h,
        data,
    }
}

/// A few still detection boxes for the HD pair (masked by the compensators).
pub fn hd_detections() -> Vec<Detection> {
    [
        (100.0, 200.0, 180.0, 400.0),
        (600.0, 300.0, 660.0, 460.0),
        (1000.0, 100.0, 1100.0, 350.0),
    ]
    .iter()
    .map(|&(x1, y1, x2, y2)| Detection::new(BBox::new(x1, y1, x2, y2), 0.9))
    .collect()
}

/// A steady pan over the HD texture, as the pipeline would hand it to a motion compensator:
/// frame `k` (0, 1, 2) is the texture moved by `k` times [`HD_SHIFT`], all with [`hd_detections`].
/// A benchmark primes a compensator with frames 0 and 1 and times frame 2, so that the timed
/// estimate sees what it sees in a stream (a previous motion, the buffers of an older frame).
pub struct HdPair {
    /// The three frames.
    pub frames: [Frame; 3],
    /// The detections of every frame.
    pub detections: Vec<Detection>,
}

impl HdPair {
    /// Renders the frames (about a second of CPU time in a debug build).
    pub fn new() -> Self {
        let frame = |k: u32| {
            let s = k as f64;
            let img = Arc::new(hd_frame((s * HD_SHIFT.0, s * HD_SHIFT.1)));
            Frame {
                index: k + 1,
                timestamp: k as f64 / 30.0,
                width: img.width,
                height: img.height,
                color: Some(img),
                ..Default::default()
            }
        };
        HdPair {
            frames: [frame(0), frame(1), frame(2)],
            detections: hd_detections(),
        }
    }

    /// The input of frame `k` (0, 1 or 2).
    pub fn input(&self, k: usize) -> MotionInput<'_> {
        MotionInput {
            frame: &self.frames[k],
            detections: &self.detections,
        }
    }

    /// Primes `comp` with frames 0 and 1.
    pub fn prime(&self, comp: &mut dyn MotionCompensator) -> Result<()> {
        comp.estimate(&self.input(0))?;
        comp.estimate(&self.input(1))?;
        Ok(())
    }

    /// The error of `warp` against the true shift: the mean distance on the corners and the
    /// centre, full resolution (`None` for a homography).
    pub fn error(&self, warp: &Warp) -> Option<f64> {
        let Warp::Affine(a) = warp else {
            return None;
        };
        let truth = Affine2::translation(HD_SHIFT.0, HD_SHIFT.1);
        Some(a.mean_corner_distance(&truth, 1280.0, 720.0))
    }
}

impl Default for HdPair {
    fn default() -> Self {
        Self::new()
    }
}

/// Prints the thread CPU time of one estimate on the HD frames (the median and the fastest of
/// `runs`, each on a fresh compensator primed with frames 0 and 1, untimed, then timed on frame 2),
/// on one thread, and the warp's error.
pub fn cpu_time_report_hd<C: MotionCompensator>(
    name: &str,
    runs: usize,
    mut make: impl FnMut() -> C,
) {
    let pair = HdPair::new();
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .expect("thread pool");
    let mut times = Vec::with_capacity(runs);
    let mut warp = Warp::IDENTITY;
    for _ in 0..runs.max(1) {
        let mut comp = make();
        pair.prime(&mut comp).expect("estimate");
        let Some(start) = thread_cpu_ns() else {
            eprintln!("{name}: thread CPU time unavailable on this system");
            return;
        };
        // The timed estimate runs on the pool's only thread, as does its clock.
        let (w, ns) = pool.install(|| {
            let t0 = thread_cpu_ns().unwrap_or(start);
            let w = comp.estimate(&pair.input(2)).expect("estimate");
            (w, thread_cpu_ns().unwrap_or(t0) - t0)
        });
        warp = w;
        times.push(ns as f64 / 1e6);
    }
    let (_, median, _) = summary(&times);
    let fastest = times.iter().copied().fold(f64::INFINITY, f64::min);
    eprintln!(
        "{name}: {median:.2} ms (fastest {fastest:.2}) of one thread's CPU time per frame (synthetic 1280x720 pan, {HD_SHIFT:?} px per frame, median of {}), error {:.3} px",
        times.len(),
        pair.error(&warp).unwrap_or(f64::NAN)
    );
}

/// The body of a plugin's divan benchmark on the HD frames: each sample primes a fresh compensator
/// from `make` with frames 0 and 1 (untimed) and times the estimate for frame 2.
pub fn bench_hd_frame<C: MotionCompensator>(
    b: divan::Bencher,
    pair: &HdPair,
    mut make: impl FnMut() -> C,
) {
    b.with_inputs(|| {
        let mut comp = make();
        pair.prime(&mut comp).expect("estimate");
        comp
    })
    .bench_local_values(|mut comp| comp.estimate(&pair.input(2)).expect("estimate"));
}

/// The environment variable naming a sequence on disk for [`sequence_report_from_env`].
pub const SEQ_ENV: &str = "ROTRACK_CMC_SEQ";

/// When `$ROTRACK_CMC_SEQ` names a MOTChallenge-layout sequence (`img1/NNNNNN.png` or `.jpg`,
/// `gmc_gt.txt`, optional `det/det.txt`; e.g. HD-PAN from
/// `crates/rotrack-imgproc/bench-opencv/make_hd_pan.py`), runs a compensator from `make` over it
/// on one thread, frames decoded one at a time (untimed), and prints the thread CPU time per
/// estimated frame (fastest, median, mean) and the warp error against the truth (mean, median,
/// max of the 5-point distance): the Rust half of the side by side with `gmc_opencv.py`.
/// Returns whether it ran.
pub fn sequence_report_from_env<C: MotionCompensator>(
    name: &str,
    make: impl FnOnce() -> C,
) -> bool {
    let Some(dir) = std::env::var_os(SEQ_ENV).map(PathBuf::from) else {
        return false;
    };
    let truth = read_gmc(&dir.join("gmc_gt.txt")).expect("gmc_gt.txt reads");
    let det = dir.join("det/det.txt");
    let detections = if det.is_file() {
        rotrack_mot::rows::read_detections(&det, Some(truth.len() as u32)).expect("det.txt reads")
    } else {
        vec![Vec::new(); truth.len()]
    };
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .expect("thread pool");
    let mut comp = make();
    let (mut times, mut errors) = (Vec::new(), Vec::new());
    for (k, true_warp) in truth.iter().enumerate() {
        let png = dir.join(format!("img1/{:06}.png", k + 1));
        let path = if png.is_file() {
            png
        } else {
            dir.join(format!("img1/{:06}.jpg", k + 1))
        };
        let img = Arc::new(rotrack_mot::images::load_color(&path).expect("frame decodes"));
        let frame = Frame {
            index: k as u32 + 1,
            timestamp: k as f64 / 30.0,
            width: img.width,
            height: img.height,
            color: Some(img),
            ..Default::default()
        };
        let input = MotionInput {
            frame: &frame,
            detections: &detections[k],
        };
        let (warp, ns) = pool.install(|| {
            let t0 = thread_cpu_ns().unwrap_or(0);
            let w = comp.estimate(&input).expect("estimate");
            (w, thread_cpu_ns().unwrap_or(0) - t0)
        });
        if k == 0 {
            continue;
        }
        let Warp::Affine(a) = warp else {
            panic!("{name}: expected an affine warp");
        };
        times.push(ns as f64 / 1e6);
        errors.push(a.mean_corner_distance(true_warp, frame.width as f64, frame.height as f64));
    }
    let (mean_t, median_t, _) = summary(&times);
    let fastest = times.iter().copied().fold(f64::INFINITY, f64::min);
    let (mean_e, median_e, max_e) = summary(&errors);
    eprintln!(
        "{name} {}: {} frames, CPU ms/frame (1 thread) fastest {fastest:.2} median {median_t:.2} mean {mean_t:.2}; error px mean {mean_e:.3} median {median_e:.3} max {max_e:.3}",
        dir.display(),
        times.len()
    );
    true
}
