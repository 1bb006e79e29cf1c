//! `camera.toml`: its `[color]`, `[depth]`, `[imu]`, `[times]` and `[images]` sections, parsing with
//! file-and-line errors, the checks serde cannot make, and conversion to the core intrinsics and IMU
//! extrinsics.

use std::path::Path;

use serde::{Deserialize, Serialize};

use rotrack_core::{Error, ImuExtrinsics, Intrinsics, Result};

use rotrack_camera::distortion::Distortion;

/// The unit of a time column (`times.txt`, `imu.csv`), as `time_unit` in `[times]` or `[imu]` states it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum TimeUnit {
    /// `"auto"` (the default): decided from the first row by [`TIME_UNIT_RULE`].
    #[default]
    Auto,
    /// `"s"`: seconds.
    S,
    /// `"ns"`: nanoseconds (converted to seconds on reading).
    Ns,
}

impl TimeUnit {
    /// Whether this is the default, [`TimeUnit::Auto`].
    pub fn is_auto(&self) -> bool {
        *self == TimeUnit::Auto
    }
}

/// How a time column is read when no `time_unit` is declared (see `docs/FORMAT.md`).
pub const TIME_UNIT_RULE: &str = "with `time_unit` absent or \"auto\", a first time that is a whole number \
of at least 1e11 means nanoseconds, a first time below 1e11 means seconds (anything else is refused), \
and in a file read as seconds a step of 1e5 or more between rows is refused";

/// `[color]` of `camera.toml`: pinhole intrinsics and size of the colour camera, and its lens
/// distortion (`distortion_model` and `distortion = [...]` in the file; absent = none).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(try_from = "ColorToml", into = "ColorToml")]
pub struct ColorCamera {
    /// Focal length along x, pixels.
    pub fx: f64,
    /// Focal length along y, pixels.
    pub fy: f64,
    /// Principal point x, pixels.
    pub cx: f64,
    /// Principal point y, pixels.
    pub cy: f64,
    /// Image width, pixels.
    pub width: u32,
    /// Image height, pixels.
    pub height: u32,
    /// Lens distortion of the colour images (and of the depth images aligned to them). The reader
    /// undistorts both, so frames are pinhole images with the intrinsics above.
    pub distortion: Distortion,
}

impl Default for ColorCamera {
    fn default() -> Self {
        ColorCamera {
            fx: 615.0,
            fy: 615.0,
            cx: 320.0,
            cy: 240.0,
            width: 640,
            height: 480,
            distortion: Distortion::None,
        }
    }
}

/// `[color]` as written in the file: the distortion as a model name and coefficients.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct ColorToml {
    fx: f64,
    fy: f64,
    cx: f64,
    cy: f64,
    width: u32,
    height: u32,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    distortion_model: Option<String>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    distortion: Option<Vec<f64>>,
}

impl TryFrom<ColorToml> for ColorCamera {
    type Error = String;

    fn try_from(c: ColorToml) -> std::result::Result<Self, String> {
        let distortion = match (&c.distortion_model, &c.distortion) {
            (None, None) => Distortion::None,
            (None, Some(_)) => {
                return Err(format!(
                    "[color] `distortion` needs `distortion_model` (one of {})",
                    rotrack_camera::distortion::DISTORTION_MODELS
                ))
            }
            (Some(m), coeffs) => Distortion::from_named(m, coeffs.as_deref().unwrap_or(&[]))
                .map_err(|e| format!("[color] {e}"))?,
        };
        Ok(ColorCamera {
            fx: c.fx,
            fy: c.fy,
            cx: c.cx,
            cy: c.cy,
            width: c.width,
            height: c.height,
            distortion,
        })
    }
}

impl From<ColorCamera> for ColorToml {
    fn from(c: ColorCamera) -> Self {
        let (model, coeffs) = match c.distortion {
            Distortion::None => (None, None),
            Distortion::PlumbBob { k1, k2, p1, p2, k3 } => {
                (Some("plumb_bob"), Some(vec![k1, k2, p1, p2, k3]))
            }
            Distortion::Equidistant { k1, k2, k3, k4 } => {
                (Some("equidistant"), Some(vec![k1, k2, k3, k4]))
            }
        };
        ColorToml {
            fx: c.fx,
            fy: c.fy,
            cx: c.cx,
            cy: c.cy,
            width: c.width,
            height: c.height,
            distortion_model: model.map(String::from),
            distortion: coeffs,
        }
    }
}

/// `[depth]` of `camera.toml`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct DepthCamera {
    /// Metres per raw unit (default 0.001: millimetres).
    pub scale_m: f64,
    /// Closer readings are invalid and written as 0 (default 0.2 m).
    pub min_m: f64,
    /// Farther readings are invalid and written as 0 (default 10 m).
    pub max_m: f64,
}

impl Default for DepthCamera {
    fn default() -> Self {
        DepthCamera {
            scale_m: 0.001,
            min_m: 0.2,
            max_m: 10.0,
        }
    }
}

/// `[imu]` of `camera.toml`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ImuMount {
    /// Rotation taking IMU-frame vectors to the colour camera frame, `v_cam = R v_imu`, row-major
    /// (default identity).
    pub rotation: [[f64; 3]; 3],
    /// The IMU time of an event that the camera stamps `t` is `t + time_offset_s` (default 0).
    pub time_offset_s: f64,
    /// Gyro scale per camera axis, each in [0.1, 10] (default `[1, 1, 1]`; written by
    /// `rotrack calibrate --write`): the camera-frame rate is `diag(gyro_scale) · rotation · ω`.
    #[serde(skip_serializing_if = "is_unit_scale")]
    pub gyro_scale: [f64; 3],
    /// Nominal sample rate in Hz (default 200), informative.
    pub rate_hz: f64,
    /// The unit of `imu.csv`'s `t` column (default [`TimeUnit::Auto`]). `time_offset_s` stays in
    /// seconds whatever the unit.
    #[serde(skip_serializing_if = "TimeUnit::is_auto")]
    pub time_unit: TimeUnit,
}

fn is_unit_scale(s: &[f64; 3]) -> bool {
    *s == [1.0; 3]
}

impl Default for ImuMount {
    fn default() -> Self {
        ImuMount {
            rotation: ImuExtrinsics::default().imu_to_camera,
            time_offset_s: 0.0,
            gyro_scale: [1.0; 3],
            rate_hz: 200.0,
            time_unit: TimeUnit::Auto,
        }
    }
}

/// `[times]` of `camera.toml` (optional): how `times.txt` states its times.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct TimesConfig {
    /// The unit of the `t` column (default [`TimeUnit::Auto`]).
    pub time_unit: TimeUnit,
}

impl TimesConfig {
    fn is_default(&self) -> bool {
        *self == TimesConfig::default()
    }
}

/// `[images]` of `camera.toml` (optional): where the frames' image files are, when not at the
/// MOTChallenge default `<imDir>/<frame:06><imExt>` (colour) and `depth/<frame:06>.png` (depth).
///
/// Colour takes `list` or `pattern` (not both), depth `depth_list` or `depth_pattern`. A list is a
/// text file, relative to the folder, with one image path per line, also relative to the folder:
/// frame k is the k-th line that is neither empty nor starts with `#`, and the list has exactly
/// `seqLength` such lines. A pattern is a path relative to the folder with one placeholder `{}` or
/// `{:0N}` (zero-padded to N digits) that takes the number `start + k - 1` for frame k.
#[derive(Debug, Clone, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ImageFiles {
    /// A list file of colour image paths.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub list: Option<String>,
    /// A colour image name pattern, e.g. `rgb/frame_{:05}.png`.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub pattern: Option<String>,
    /// A list file of depth image paths.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub depth_list: Option<String>,
    /// A depth image name pattern, e.g. `depth/{:05}.png`.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub depth_pattern: Option<String>,
    /// The number that frame 1 takes in both patterns (default 1).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub start: Option<u32>,
}

impl ImageFiles {
    fn is_default(&self) -> bool {
        *self == ImageFiles::default()
    }

    /// Checks the keys' combinations and the patterns.
    pub fn check(&self) -> std::result::Result<(), String> {
        if self.list.is_some() && self.pattern.is_some() {
            return Err("[images] give `list` or `pattern`, not both".into());
        }
        if self.depth_list.is_some() && self.depth_pattern.is_some() {
            return Err("[images] give `depth_list` or `depth_pattern`, not both".into());
        }
        if self.start.is_some() && self.pattern.is_none() && self.depth_pattern.is_none() {
            return Err("[images] `start` needs `pattern` or `depth_pattern`".into());
        }
        for (key, v) in [
            ("list", &self.list),
            ("pattern", &self.pattern),
            ("depth_list", &self.depth_list),
            ("depth_pattern", &self.depth_pattern),
        ] {
            let Some(v) = v else { continue };
            if v.trim().is_empty() {
                return Err(format!("[images] `{key}` is empty"));
            }
            if Path::new(v).is_absolute() {
                return Err(format!(
                    "[images] `{key}` = `{v}` must be relative to the sequence folder"
                ));
            }
            if key.ends_with("pattern") {
                NamePattern::parse(v).map_err(|e| format!("[images] `{key}`: {e}"))?;
            }
        }
        Ok(())
    }
}

/// A parsed image name pattern: `prefix`, the number zero-padded to `width` digits, `suffix`.
#[derive(Debug, Clone, PartialEq, Eq)]
pub(super) struct NamePattern {
    pub(super) prefix: String,
    pub(super) width: usize,
    pub(super) suffix: String,
}

impl NamePattern {
    /// Parses `a{}b` or `a{:0N}b` (N at most 20); exactly one placeholder, no other braces.
    pub(super) fn parse(p: &str) -> std::result::Result<NamePattern, String> {
        let bad = || {
            format!("`{p}` needs exactly one placeholder `{{}}` or `{{:0N}}` (N = 1..20 digits) and no other braces")
        };
        let open = p.find('{').ok_or_else(bad)?;
        let close = p[open..].find('}').ok_or_else(bad)? + open;
        let (prefix, spec, suffix) = (&p[..open], &p[open + 1..close], &p[close + 1..]);
        if prefix.contains(['{', '}']) || suffix.contains(['{', '}']) {
            return Err(bad());
        }
        let width = match spec {
            "" => 0,
            s => {
                let digits = s.strip_prefix(":0").ok_or_else(bad)?;
                match digits.parse::<usize>() {
                    Ok(n)
                        if (1..=20).contains(&n) && digits.bytes().all(|b| b.is_ascii_digit()) =>
                    {
                        n
                    }
                    _ => return Err(bad()),
                }
            }
        };
        Ok(NamePattern {
            prefix: prefix.to_string(),
            width,
            suffix: suffix.to_string(),
        })
    }

    /// The name for number `n`.
    pub(super) fn name(&self, n: u64) -> String {
        format!("{}{n:0w$}{}", self.prefix, self.suffix, w = self.width)
    }
}

/// The contents of `camera.toml`.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CameraFile {
    /// Colour intrinsics, size and distortion.
    pub color: ColorCamera,
    /// Depth scale and valid range.
    #[serde(default)]
    pub depth: DepthCamera,
    /// IMU mounting and clock.
    #[serde(default)]
    pub imu: ImuMount,
    /// How `times.txt` states its times (optional).
    #[serde(default, skip_serializing_if = "TimesConfig::is_default")]
    pub times: TimesConfig,
    /// Where the image files are, when not at the default names (optional).
    #[serde(default, skip_serializing_if = "ImageFiles::is_default")]
    pub images: ImageFiles,
}

impl CameraFile {
    /// Reads and checks a `camera.toml` (a regular file of at most
    /// [`MAX_DESCRIPTION_BYTES`](rotrack_core::fs::MAX_DESCRIPTION_BYTES)); errors name the file
    /// (and line for syntax errors).
    pub fn read(path: &Path) -> Result<CameraFile> {
        let text =
            rotrack_core::fs::read_text_limited(path, rotrack_core::fs::MAX_DESCRIPTION_BYTES)?;
        Self::parse(&text, path)
    }

    /// Parses and checks the text of a `camera.toml`; `path` names it in errors.
    pub fn parse(text: &str, path: &Path) -> Result<CameraFile> {
        let cam: CameraFile = toml::from_str(text).map_err(|e| {
            let line = e
                .span()
                .map(|s| text[..s.start.min(text.len())].lines().count().max(1))
                .unwrap_or(0);
            Error::parse(path, line, e.message().trim().to_string())
        })?;
        cam.check().map_err(|m| Error::parse(path, 0, m))?;
        Ok(cam)
    }

    /// Checks values that serde cannot: positive focal lengths and sizes, finite numbers, a rotation.
    pub fn check(&self) -> std::result::Result<(), String> {
        let c = &self.color;
        if ![c.fx, c.fy, c.cx, c.cy].iter().all(|v| v.is_finite()) || c.fx <= 0.0 || c.fy <= 0.0 {
            return Err("[color] fx, fy must be positive and fx, fy, cx, cy finite".into());
        }
        if c.width == 0 || c.height == 0 {
            return Err("[color] width and height must be positive".into());
        }
        let finite = match c.distortion {
            Distortion::None => true,
            Distortion::PlumbBob { k1, k2, p1, p2, k3 } => {
                [k1, k2, p1, p2, k3].iter().all(|v| v.is_finite())
            }
            Distortion::Equidistant { k1, k2, k3, k4 } => {
                [k1, k2, k3, k4].iter().all(|v| v.is_finite())
            }
        };
        if !finite {
            return Err("[color] distortion has a non-finite coefficient".into());
        }
        let d = &self.depth;
        if !(d.scale_m.is_finite() && d.scale_m > 0.0) {
            return Err("[depth] scale_m must be positive".into());
        }
        if !(d.min_m.is_finite() && d.max_m.is_finite() && d.min_m >= 0.0 && d.max_m > d.min_m) {
            return Err("[depth] needs 0 <= min_m < max_m".into());
        }
        rotrack_core::rotation::check_rotation(
            &self.imu.rotation,
            rotrack_core::rotation::ROTATION_TOLERANCE,
        )
        .map_err(|e| format!("[imu] rotation: {e}"))?;
        rotrack_core::check_time_offset("[imu] time_offset_s", self.imu.time_offset_s)?;
        rotrack_core::gyro::check_gyro_scale("[imu] gyro_scale", &self.imu.gyro_scale)?;
        if !(self.imu.rate_hz.is_finite() && self.imu.rate_hz > 0.0) {
            return Err("[imu] rate_hz must be positive".into());
        }
        self.images.check()
    }

    /// Writes the file as TOML, every section included (distortion, time units, image names), so
    /// [`Self::read`] gives the same value back.
    pub fn write(&self, path: &Path) -> Result<()> {
        let text = toml::to_string(self)
            .map_err(|e| Error::parse(path, 0, format!("cannot serialize: {e}")))?;
        std::fs::write(path, text).map_err(|e| Error::io(path, e))
    }

    /// The colour intrinsics.
    pub fn intrinsics(&self) -> Intrinsics {
        Intrinsics {
            fx: self.color.fx,
            fy: self.color.fy,
            cx: self.color.cx,
            cy: self.color.cy,
        }
    }

    /// The IMU rotation, clock offset and gyro scale.
    pub fn imu_extrinsics(&self) -> ImuExtrinsics {
        ImuExtrinsics {
            imu_to_camera: self.imu.rotation,
            time_offset_s: self.imu.time_offset_s,
            gyro_scale: self.imu.gyro_scale,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::fixtures::small_camera;

    #[test]
    fn rejects_bad_camera_files() {
        let p = Path::new("cam/camera.toml");
        let e = CameraFile::parse("[color]\nfx = 1.0\n", p)
            .unwrap_err()
            .to_string();
        assert!(e.contains("camera.toml") && e.contains("fy"), "{e}");
        let good = toml::to_string(&small_camera()).unwrap();
        let e = CameraFile::parse(&format!("{good}\n[extra]\nx = 1\n"), p)
            .unwrap_err()
            .to_string();
        assert!(e.contains("extra"), "{e}");
        let bad_rot = good.replace("rotation = [[1.0, 0.0, 0.0]", "rotation = [[2.0, 0.0, 0.0]");
        assert_ne!(bad_rot, good, "the rotation line should be rewritten");
        let e = CameraFile::parse(&bad_rot, p).unwrap_err().to_string();
        assert!(e.contains("rotation"), "{e}");
        // The gyro scale: read and written back, and each axis checked against [0.1, 10].
        let scaled = good.replace("rate_hz", "gyro_scale = [0.98, 1.02, 1.0]\nrate_hz");
        let cam = CameraFile::parse(&scaled, p).unwrap();
        assert_eq!(cam.imu_extrinsics().gyro_scale, [0.98, 1.02, 1.0]);
        assert_eq!(
            CameraFile::parse(&toml::to_string(&cam).unwrap(), p).unwrap(),
            cam
        );
        let e = CameraFile::parse(&scaled.replace("1.02", "0.05"), p)
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("camera.toml") && e.contains("gyro_scale[1]"),
            "{e}"
        );
        // The documented example in docs/FORMAT.md parses.
        let doc = "[color]\nfx = 615.0\nfy = 615.0\ncx = 320.0\ncy = 240.0\nwidth = 640\nheight = 480\n\n[depth]\nscale_m = 0.001\nmin_m = 0.2\nmax_m = 10.0\n\n[imu]\nrotation = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]\ntime_offset_s = 0.0\nrate_hz = 200.0\n";
        assert_eq!(CameraFile::parse(doc, p).unwrap(), CameraFile::default());
    }

    #[test]
    fn time_offset_is_bounded_and_the_file_read_bounded() {
        let p = Path::new("seq/camera.toml");
        let doc = "[color]\nfx = 615.0\nfy = 615.0\ncx = 320.0\ncy = 240.0\nwidth = 640\nheight = 480\n\n[imu]\nrotation = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]\ntime_offset_s = OFFSET\nrate_hz = 200.0\n";
        for bad in ["-1e300", "10.5", "-11", "3600"] {
            let e = CameraFile::parse(&doc.replace("OFFSET", bad), p)
                .unwrap_err()
                .to_string();
            assert!(
                e.contains("seq/camera.toml")
                    && e.contains("[imu] time_offset_s")
                    && e.contains("[-10, 10] seconds"),
                "{bad}: {e}"
            );
        }
        for ok in ["-10.0", "0.005", "10.0"] {
            assert!(
                CameraFile::parse(&doc.replace("OFFSET", ok), p).is_ok(),
                "{ok}"
            );
        }
        let e = CameraFile::read(Path::new("/dev/zero"))
            .unwrap_err()
            .to_string();
        assert!(e.contains("not a regular file"), "{e}");
    }
}

#[cfg(test)]
mod layout_tests {
    use super::*;
    use crate::fixtures::small_camera;

    const P: &str = "seq/camera.toml";

    fn with_color(extra: &str) -> String {
        format!("[color]\nfx = 50.0\nfy = 52.0\ncx = 4.0\ncy = 3.0\nwidth = 8\nheight = 6\n{extra}")
    }

    #[test]
    fn distortion_is_parsed_refused_and_round_tripped() {
        let p = Path::new(P);
        let cam = CameraFile::parse(
            &with_color(
                "distortion_model = \"plumb_bob\"\ndistortion = [-0.2, 0.05, 0.001, -0.002, 0.0]\n",
            ),
            p,
        )
        .unwrap();
        assert_eq!(
            cam.color.distortion,
            Distortion::PlumbBob {
                k1: -0.2,
                k2: 0.05,
                p1: 0.001,
                p2: -0.002,
                k3: 0.0
            }
        );
        // ROS names and RealSense's rational_polynomial with zero extras are taken.
        for (model, coeffs) in [
            ("radtan", "[0.1, 0.0, 0.0, 0.0]"),
            ("rational_polynomial", "[0.1, 0, 0, 0, 0, 0, 0, 0]"),
            ("equidistant", "[0.01, 0.0, 0.0, 0.0]"),
        ] {
            let text = with_color(&format!(
                "distortion_model = \"{model}\"\ndistortion = {coeffs}\n"
            ));
            let cam = CameraFile::parse(&text, p).unwrap();
            assert!(!cam.color.distortion.is_none(), "{model}");
        }
        // Zero coefficients and `none` are no distortion; absent keys too.
        let none = with_color("distortion_model = \"plumb_bob\"\ndistortion = [0, 0, 0, 0, 0]\n");
        assert!(CameraFile::parse(&none, p)
            .unwrap()
            .color
            .distortion
            .is_none());
        let none = with_color("distortion_model = \"none\"\n");
        assert!(CameraFile::parse(&none, p)
            .unwrap()
            .color
            .distortion
            .is_none());
        // Refusals name the file, the section and the model.
        for (extra, needle) in [
            (
                "distortion_model = \"double_sphere\"\ndistortion = [0.1, 0.2]\n",
                "double_sphere",
            ),
            ("distortion = [0.1, 0, 0, 0, 0]\n", "distortion_model"),
            (
                "distortion_model = \"equidistant\"\ndistortion = [0.1]\n",
                "4 coefficients",
            ),
            (
                "distortion_model = \"plumb_bob\"\ndistortion = \"0.1\"\n",
                "camera.toml:9",
            ),
        ] {
            let e = CameraFile::parse(&with_color(extra), p)
                .unwrap_err()
                .to_string();
            assert!(e.contains("camera.toml") && e.contains(needle), "{e}");
        }
        // Written back with the model and coefficients, and read back the same.
        let mut cam = small_camera();
        cam.color.distortion = Distortion::Equidistant {
            k1: -0.01,
            k2: 0.05,
            k3: -0.05,
            k4: 0.01,
        };
        cam.imu.time_unit = TimeUnit::Ns;
        cam.times.time_unit = TimeUnit::S;
        cam.images.pattern = Some("rgb/{:05}.jpg".into());
        cam.images.depth_list = Some("depth.txt".into());
        cam.images.start = Some(0);
        let text = toml::to_string(&cam).unwrap();
        assert!(
            text.contains("distortion_model = \"equidistant\"") && text.contains("[images]"),
            "{text}"
        );
        assert_eq!(CameraFile::parse(&text, p).unwrap(), cam);
        // The defaults add nothing to a written file.
        let plain = toml::to_string(&small_camera()).unwrap();
        assert!(
            !plain.contains("distortion")
                && !plain.contains("time_unit")
                && !plain.contains("[images]")
        );
        // A non-finite coefficient set in code is refused by `check`.
        cam.color.distortion = Distortion::PlumbBob {
            k1: f64::NAN,
            k2: 0.0,
            p1: 0.0,
            p2: 0.0,
            k3: 0.0,
        };
        assert!(cam.check().unwrap_err().contains("distortion"));
    }

    #[test]
    fn images_and_time_units_are_checked() {
        let p = Path::new(P);
        let ok = with_color(
            "[times]\ntime_unit = \"ns\"\n[imu]\ntime_unit = \"s\"\n[images]\nlist = \"rgb.txt\"\ndepth_pattern = \"depth/{}.png\"\nstart = 0\n",
        );
        let cam = CameraFile::parse(&ok, p).unwrap();
        assert_eq!(cam.times.time_unit, TimeUnit::Ns);
        assert_eq!(cam.imu.time_unit, TimeUnit::S);
        assert_eq!(cam.images.list.as_deref(), Some("rgb.txt"));
        for (extra, needle) in [
            ("[times]\ntime_unit = \"ms\"\n", "ms"),
            (
                "[images]\nlist = \"a.txt\"\npattern = \"{}.png\"\n",
                "not both",
            ),
            ("[images]\nstart = 3\n", "start"),
            ("[images]\npattern = \"frame.png\"\n", "placeholder"),
            ("[images]\npattern = \"f{}{}.png\"\n", "placeholder"),
            ("[images]\npattern = \"f{:5}.png\"\n", "placeholder"),
            ("[images]\npattern = \"f{:021}.png\"\n", "placeholder"),
            ("[images]\nlist = \"/abs/list.txt\"\n", "relative"),
            ("[images]\ncolour = \"x\"\n", "colour"),
        ] {
            let e = CameraFile::parse(&with_color(extra), p)
                .unwrap_err()
                .to_string();
            assert!(
                e.contains("camera.toml") && e.contains(needle),
                "{extra}: {e}"
            );
        }
        let pat = NamePattern::parse("rgb/frame_{:05}.png").unwrap();
        assert_eq!(pat.name(42), "rgb/frame_00042.png");
        assert_eq!(NamePattern::parse("{}").unwrap().name(7), "7");
        assert_eq!(NamePattern::parse("a{:02}").unwrap().name(1234), "a1234");
    }
}
