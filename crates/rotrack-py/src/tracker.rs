//! `rotrack.Tracker`: the streaming tracker ([`LiveTracker`]) with boxmot's `update` interface.

use std::path::PathBuf;
use std::sync::{Arc, Mutex};

use numpy::ndarray::Array2;
use numpy::{IntoPyArray, PyArray1, PyArray2};
use pyo3::exceptions::{PyTypeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::PyDict;
use rotrack::core::{
    ColorImage, DepthImage, Detection, ImuExtrinsics, ImuSample, Intrinsics, TrackOutput,
};
use rotrack::pipeline::PipelineConfig;
use rotrack::{CameraSetup, LiveFrame, LiveTracker};

use crate::convert;
use crate::errors::{to_py, RotrackError};

/// Configs built into the package, by name, as `(name, embedded file of configs/)`
/// ([`rotrack::pipeline::embedded`]).
const BUILTIN: [(&str, &str); 3] = [
    ("botsort", "botsort.toml"),
    ("bytetrack", "bytetrack.toml"),
    ("rotrack", "rotrack.toml"),
];

/// The config built in as `name` (the `<built-in NAME>` source of its errors).
fn builtin(name: &str, file: &str) -> PyResult<PipelineConfig> {
    let text = rotrack::pipeline::embedded::get(file).ok_or_else(|| {
        RotrackError::new_err(format!("built-in config `{name}` ({file}) is not embedded"))
    })?;
    PipelineConfig::from_str(text, &format!("<built-in {name}>")).map_err(to_py)
}

/// Columns of a row of `update`'s result.
const COLUMNS: usize = 8;
/// Columns added by `update(..., points=True)`: `u, v, depth, x, y, z` of the track's 3D point.
const POINT_COLUMNS: usize = 6;

/// The size a tracker assumes until an image shows the real one (boxes are not checked against
/// it; only images are).
const UNKNOWN_SIZE: u32 = 1 << 16;

struct State {
    live: LiveTracker,
    /// Whether the camera size was given or taken from an image.
    size_known: bool,
    /// Frames pushed.
    frames: u32,
    last_t: Option<f64>,
    /// The last frame's tracks.
    last: Vec<TrackOutput>,
}

/// A multi-object tracker built from a ROTrack config, fed frame by frame.
///
/// `Tracker(config="botsort", frame_rate=30, size=None, intrinsics=None, imu_to_camera=None,
/// imu_time_offset=0.0, depth_scale=0.001, gyro_scale=None)`: `config` is a config file path, TOML text, or a
/// built-in config name (`botsort`, `bytetrack`, `rotrack`). A config's `motfile` detector (which
/// reads a sequence's det.txt) is replaced by `external`: the detections come with each `update`.
#[pyclass(module = "rotrack")]
pub struct Tracker {
    state: Mutex<State>,
    frame_rate: f64,
    depth_scale: f64,
    name: String,
    /// What `reset` builds again.
    cfg: PipelineConfig,
    camera: CameraSetup,
}

/// Reads the config argument: a path, a built-in name or TOML text.
fn load_config(config: &Bound<'_, PyAny>) -> PyResult<PipelineConfig> {
    if !config.is_instance_of::<pyo3::types::PyString>() {
        if config.hasattr("__fspath__")? {
            let path: PathBuf = config.extract()?;
            return PipelineConfig::from_file(&path).map_err(to_py);
        }
        return Err(PyTypeError::new_err(format!(
            "config must be a path, a built-in config name or TOML text, got {}",
            config.get_type().name()?
        )));
    }
    let text: String = config.extract()?;
    let path = PathBuf::from(&text);
    if !text.contains('\n') && path.is_file() {
        return PipelineConfig::from_file(&path).map_err(to_py);
    }
    if let Some((name, file)) = BUILTIN.iter().find(|(n, _)| *n == text) {
        return builtin(name, file);
    }
    if text.contains('\n') || text.contains('=') {
        return PipelineConfig::from_str(&text, "<config text>").map_err(to_py);
    }
    let names: Vec<&str> = BUILTIN.iter().map(|(n, _)| *n).collect();
    Err(PyValueError::new_err(format!(
        "config `{text}` is neither a file, a built-in config ({}) nor TOML text",
        names.join(", ")
    )))
}

fn imu_extrinsics(
    imu_to_camera: Option<Vec<Vec<f64>>>,
    offset: f64,
    gyro_scale: Option<(f64, f64, f64)>,
) -> PyResult<Option<ImuExtrinsics>> {
    if !offset.is_finite() {
        return Err(PyValueError::new_err(format!(
            "imu_time_offset {offset} is not finite"
        )));
    }
    let scale = gyro_scale.map_or([1.0; 3], |(x, y, z)| [x, y, z]);
    rotrack::core::gyro::check_gyro_scale("gyro_scale", &scale).map_err(PyValueError::new_err)?;
    let Some(m) = imu_to_camera else {
        return Ok(None);
    };
    if m.len() != 3 || m.iter().any(|r| r.len() != 3) {
        return Err(PyValueError::new_err(
            "imu_to_camera must be a 3x3 rotation matrix",
        ));
    }
    let mut r = [[0.0; 3]; 3];
    for (i, row) in m.iter().enumerate() {
        r[i].copy_from_slice(row);
    }
    use rotrack::core::rotation::{check_rotation, ROTATION_TOLERANCE};
    check_rotation(&r, ROTATION_TOLERANCE).map_err(|e| {
        PyValueError::new_err(format!("imu_to_camera is not a rotation matrix: {e}"))
    })?;
    Ok(Some(ImuExtrinsics {
        imu_to_camera: r,
        time_offset_s: offset,
        gyro_scale: scale,
    }))
}

impl Tracker {
    fn lock(&self) -> PyResult<std::sync::MutexGuard<'_, State>> {
        self.state
            .lock()
            .map_err(|_| RotrackError::new_err("the tracker was poisoned by an earlier panic"))
    }
}

/// Processes one frame (called without the GIL).
fn step(
    st: &mut State,
    frame_rate: f64,
    dets: Option<Vec<Detection>>,
    color: Option<Arc<ColorImage>>,
    depth: Option<Arc<DepthImage>>,
    timestamp: Option<f64>,
) -> PyResult<Vec<f64>> {
    let shown = color
        .as_ref()
        .map(|c| (c.width, c.height))
        .or(depth.as_ref().map(|d| (d.width, d.height)));
    if let Some((w, h)) = shown.filter(|_| !st.size_known) {
        if st.frames > 0 {
            return Err(PyValueError::new_err(
                "the first frames came without an image, so the camera size is unknown: pass \
                 size=(width, height) to Tracker, or images from the first frame on",
            ));
        }
        let camera = CameraSetup {
            width: w,
            height: h,
            ..st.live.camera()
        };
        st.live.set_camera(camera).map_err(to_py)?;
        st.size_known = true;
    }
    let t = match timestamp {
        Some(t) => t,
        None => st.last_t.map_or(0.0, |p| p + 1.0 / frame_rate),
    };
    let out = st
        .live
        .push_frame(
            LiveFrame {
                timestamp: t,
                color,
                depth,
            },
            dets,
        )
        .map_err(to_py)?;
    st.frames += 1;
    st.last_t = Some(t);
    let mut rows = Vec::with_capacity(out.tracks.len() * COLUMNS);
    for tr in &out.tracks {
        let b = tr.bbox;
        rows.extend_from_slice(&[
            b.x1,
            b.y1,
            b.x2,
            b.y2,
            tr.id as f64,
            tr.score,
            tr.class_id as f64,
            tr.det_index.map_or(-1.0, |i| i as f64),
        ]);
    }
    st.last = out.tracks;
    Ok(rows)
}

#[pymethods]
impl Tracker {
    #[new]
    #[pyo3(signature = (config = None, frame_rate = 30.0, size = None, intrinsics = None,
                        imu_to_camera = None, imu_time_offset = 0.0, depth_scale = 0.001,
                        gyro_scale = None))]
    #[allow(clippy::too_many_arguments)]
    fn new(
        py: Python<'_>,
        config: Option<&Bound<'_, PyAny>>,
        frame_rate: f64,
        size: Option<(u32, u32)>,
        intrinsics: Option<(f64, f64, f64, f64)>,
        imu_to_camera: Option<Vec<Vec<f64>>>,
        imu_time_offset: f64,
        depth_scale: f64,
        gyro_scale: Option<(f64, f64, f64)>,
    ) -> PyResult<Self> {
        let mut cfg = match config {
            Some(c) => load_config(c)?,
            None => builtin(BUILTIN[0].0, BUILTIN[0].1)?,
        };
        if cfg.detector.get("kind").and_then(|k| k.as_str()) == Some("motfile") {
            cfg.detector = toml::Table::from_iter([("kind".to_string(), "external".into())]);
        }
        // The refusals of `rotrack check`: registered kinds, valid fields, the backend rules.
        cfg.check().map_err(to_py)?;
        if !(depth_scale.is_finite() && depth_scale > 0.0) {
            return Err(PyValueError::new_err(format!(
                "depth_scale must be positive, got {depth_scale}"
            )));
        }
        let intrinsics = match intrinsics {
            Some((fx, fy, cx, cy)) => {
                if ![fx, fy, cx, cy].iter().all(|v| v.is_finite()) || fx <= 0.0 || fy <= 0.0 {
                    return Err(PyValueError::new_err(
                        "intrinsics (fx, fy, cx, cy) must be finite with fx, fy > 0",
                    ));
                }
                Some(Intrinsics { fx, fy, cx, cy })
            }
            None => None,
        };
        // What the config needs from the camera, asked for by its keyword here rather than as a
        // missing input on the first frame.
        let motion = cfg
            .motion
            .as_ref()
            .and_then(|m| m.get("kind"))
            .and_then(|k| k.as_str())
            .unwrap_or("none")
            .to_string();
        if matches!(motion.as_str(), "imu" | "gyroflow") && imu_to_camera.is_none() {
            return Err(PyValueError::new_err(format!(
                "config `{}` compensates robot motion from the gyro (motion `{motion}`): pass \
                 imu_to_camera=<3x3 rotation, IMU axes to camera axes> (and imu_time_offset=) to \
                 Tracker, and IMU samples with push_imu(t, gyro); or use config=\"botsort\"",
                cfg.name
            )));
        }
        if cfg.locates() && intrinsics.is_none() {
            return Err(PyValueError::new_err(format!(
                "config `{}` locates targets in 3D: pass intrinsics=(fx, fy, cx, cy) to Tracker \
                 (and depth= images to update); or use a config without [locate]",
                cfg.name
            )));
        }
        let (width, height) = size.unwrap_or((UNKNOWN_SIZE, UNKNOWN_SIZE));
        let camera = CameraSetup {
            width,
            height,
            intrinsics,
            imu_extrinsics: imu_extrinsics(imu_to_camera, imu_time_offset, gyro_scale)?,
        };
        let name = cfg.name.clone();
        let live = py
            .detach(|| LiveTracker::new(&cfg, camera, frame_rate))
            .map_err(to_py)?;
        Ok(Tracker {
            state: Mutex::new(State {
                live,
                size_known: size.is_some(),
                frames: 0,
                last_t: None,
                last: Vec::new(),
            }),
            frame_rate,
            depth_scale,
            name,
            cfg,
            camera,
        })
    }

    /// Starts over: no tracks, frame count 0, ids from 1 again, the camera as given to the
    /// constructor (a new sequence or a camera that was moved).
    fn reset(&self, py: Python<'_>) -> PyResult<()> {
        let live = py
            .detach(|| LiveTracker::new(&self.cfg, self.camera, self.frame_rate))
            .map_err(to_py)?;
        let mut st = self.lock()?;
        let size_known = self.camera.width != UNKNOWN_SIZE;
        *st = State {
            live,
            size_known,
            frames: 0,
            last_t: None,
            last: Vec::new(),
        };
        Ok(())
    }

    /// Tracks one frame and returns an `(M, 8)` float64 array of the frame's tracks, one row
    /// `(x1, y1, x2, y2, id, score, class, det_index)` each (boxmot's layout; the box is the
    /// track's Kalman state, `det_index` the row of `dets` it was matched to on this frame, -1 if
    /// none). With `points=True` each row goes on with the track's 3D point, `(u, v, depth, x, y,
    /// z)` (`(M, 14)`; NaN where the track has none; `points()` has the point sources).
    #[pyo3(signature = (dets = None, image = None, depth = None, timestamp = None, points = false))]
    fn update<'py>(
        &self,
        py: Python<'py>,
        dets: Option<&Bound<'py, PyAny>>,
        image: Option<&Bound<'py, PyAny>>,
        depth: Option<&Bound<'py, PyAny>>,
        timestamp: Option<f64>,
        points: bool,
    ) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let dets = dets.map(convert::detections).transpose()?;
        let needs_color = self.lock()?.live.needs_color();
        // The image is copied only when a stage reads colour; otherwise only its size is used.
        let color = match image {
            Some(i) if needs_color => Some(convert::color_image(i)?),
            Some(i) => {
                if i.cast::<numpy::PyArrayDyn<u8>>().is_err() {
                    // The same checks and messages as a read image.
                    convert::color_image(i)?;
                }
                let shape: Vec<usize> = i.getattr("shape")?.extract()?;
                if shape.len() != 3 || shape[2] != 3 || shape[0] == 0 || shape[1] == 0 {
                    return Err(PyValueError::new_err(format!(
                        "image must have shape (H, W, 3) (RGB), got {shape:?}"
                    )));
                }
                self.note_size(shape[1], shape[0])?;
                None
            }
            None => None,
        };
        let depth = depth
            .map(|d| convert::depth_image(d, self.depth_scale))
            .transpose()?;
        let fps = self.frame_rate;
        let rows = py.detach(|| {
            let mut st = self.state.lock().map_err(|_| {
                RotrackError::new_err("the tracker was poisoned by an earlier panic")
            })?;
            step(&mut st, fps, dets, color, depth, timestamp)
        })?;
        let n = rows.len() / COLUMNS;
        if !points {
            let array = Array2::from_shape_vec((n, COLUMNS), rows)
                .map_err(|e| RotrackError::new_err(e.to_string()))?;
            return Ok(array.into_pyarray(py));
        }
        let st = self.lock()?;
        let wide = COLUMNS + POINT_COLUMNS;
        let mut joined = Vec::with_capacity(n * wide);
        for (row, t) in rows.chunks_exact(COLUMNS).zip(&st.last) {
            joined.extend_from_slice(row);
            match t.point {
                Some(p) => joined.extend_from_slice(&[
                    p.pixel.0, p.pixel.1, p.depth_m, p.xyz[0], p.xyz[1], p.xyz[2],
                ]),
                None => joined.extend_from_slice(&[f64::NAN; POINT_COLUMNS]),
            }
        }
        let array = Array2::from_shape_vec((n, wide), joined)
            .map_err(|e| RotrackError::new_err(e.to_string()))?;
        Ok(array.into_pyarray(py))
    }

    /// Adds one IMU sample: time `t` in seconds (IMU clock), `gyro` (3 rad/s), `accel` (3 m/s²,
    /// zeros when not given). Needs `imu_to_camera`; samples must come in time order.
    #[pyo3(signature = (t, gyro, accel = None))]
    fn push_imu(&self, t: f64, gyro: [f64; 3], accel: Option<[f64; 3]>) -> PyResult<()> {
        let sample = ImuSample {
            t,
            gyro,
            accel: accel.unwrap_or([0.0; 3]),
        };
        self.lock()?.live.push_imu(sample).map_err(to_py)
    }

    /// The 3D target points of the last frame's tracks (configs with `[locate]`), as a dict of
    /// arrays: `id` (M,) int64, `uv` (M, 2) tracking pixel, `depth` (M,) metres (0 when none),
    /// `xyz` (M, 3) camera-frame metres, `sigma` (M,) the 1σ depth uncertainty in metres (the
    /// depth noise at a reading; growing with the hidden time for a held or predicted point; 0
    /// without depth), and `source` (list of M str: `center`, `kept-offset`, `new-mask`, `held`,
    /// `predicted`, `no-depth`, `depth-layer`).
    fn points<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let st = self.lock()?;
        let pts: Vec<(u64, rotrack::core::TargetPoint)> = st
            .last
            .iter()
            .filter_map(|t| t.point.map(|p| (t.id, p)))
            .collect();
        let m = pts.len();
        let ids: Vec<i64> = pts.iter().map(|(id, _)| *id as i64).collect();
        let uv: Vec<f64> = pts
            .iter()
            .flat_map(|(_, p)| [p.pixel.0, p.pixel.1])
            .collect();
        let depth: Vec<f64> = pts.iter().map(|(_, p)| p.depth_m).collect();
        let xyz: Vec<f64> = pts.iter().flat_map(|(_, p)| p.xyz).collect();
        let sigma: Vec<f64> = pts.iter().map(|(_, p)| p.sigma_m).collect();
        let source: Vec<&str> = pts
            .iter()
            .map(|(_, p)| rotrack::locate::points::source_name(p.source))
            .collect();
        let shape = |v: Vec<f64>, c: usize| {
            Array2::from_shape_vec((m, c), v).map_err(|e| RotrackError::new_err(e.to_string()))
        };
        let d = PyDict::new(py);
        d.set_item("id", PyArray1::from_vec(py, ids))?;
        d.set_item("uv", shape(uv, 2)?.into_pyarray(py))?;
        d.set_item("depth", PyArray1::from_vec(py, depth))?;
        d.set_item("xyz", shape(xyz, 3)?.into_pyarray(py))?;
        d.set_item("sigma", PyArray1::from_vec(py, sigma))?;
        d.set_item("source", source)?;
        Ok(d)
    }

    /// Frames processed so far.
    #[getter]
    fn frame_count(&self) -> PyResult<u32> {
        Ok(self.lock()?.frames)
    }

    /// Whether `update` needs `image` (a stage of the config reads colour).
    #[getter]
    fn needs_image(&self) -> PyResult<bool> {
        Ok(self.lock()?.live.needs_color())
    }

    /// The config's name.
    #[getter]
    fn name(&self) -> String {
        self.name.clone()
    }

    /// The names of the built-in configs.
    #[staticmethod]
    fn builtin_configs() -> Vec<&'static str> {
        BUILTIN.iter().map(|(n, _)| *n).collect()
    }

    fn __repr__(&self) -> PyResult<String> {
        let st = self.lock()?;
        Ok(format!(
            "Tracker(config={:?}, frame_rate={}, frames={})",
            self.name, self.frame_rate, st.frames
        ))
    }
}

impl Tracker {
    /// Takes the camera size from an image that is not otherwise read.
    fn note_size(&self, w: usize, h: usize) -> PyResult<()> {
        let mut st = self.lock()?;
        let (w, h) = (
            u32::try_from(w).map_err(|_| PyValueError::new_err("image too wide"))?,
            u32::try_from(h).map_err(|_| PyValueError::new_err("image too tall"))?,
        );
        let cam = st.live.camera();
        if st.size_known {
            if (cam.width, cam.height) != (w, h) {
                return Err(PyValueError::new_err(format!(
                    "image is {w}x{h} but the camera is {}x{}",
                    cam.width, cam.height
                )));
            }
            return Ok(());
        }
        if st.frames > 0 {
            return Err(PyValueError::new_err(
                "the first frames came without an image, so the camera size is unknown: pass \
                 size=(width, height) to Tracker, or images from the first frame on",
            ));
        }
        st.live
            .set_camera(CameraSetup {
                width: w,
                height: h,
                ..cam
            })
            .map_err(to_py)?;
        st.size_known = true;
        Ok(())
    }
}
