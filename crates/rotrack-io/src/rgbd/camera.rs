//! `camera.toml`: its `[color]`, `[depth]` and `[imu]` sections, parsing with file-and-line errors,
//! the checks serde cannot make, and conversion to the core intrinsics and IMU extrinsics.

use std::path::Path;

use serde::{Deserialize, Serialize};

use rotrack_core::{Error, ImuExtrinsics, Intrinsics, Result};

/// `[color]` of `camera.toml`: pinhole intrinsics and size of the colour camera.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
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
    /// Nominal sample rate in Hz (default 200), informative.
    pub rate_hz: f64,
}

impl Default for ImuMount {
    fn default() -> Self {
        ImuMount {
            rotation: ImuExtrinsics::default().imu_to_camera,
            time_offset_s: 0.0,
            rate_hz: 200.0,
        }
    }
}

/// The contents of `camera.toml`.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CameraFile {
    /// Colour intrinsics and size.
    pub color: ColorCamera,
    /// Depth scale and valid range.
    #[serde(default)]
    pub depth: DepthCamera,
    /// IMU mounting and clock.
    #[serde(default)]
    pub imu: ImuMount,
}

impl CameraFile {
    /// Reads and checks a `camera.toml`; errors name the file (and line for syntax errors).
    pub fn read(path: &Path) -> Result<CameraFile> {
        let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, e))?;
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
        let d = &self.depth;
        if !(d.scale_m.is_finite() && d.scale_m > 0.0) {
            return Err("[depth] scale_m must be positive".into());
        }
        if !(d.min_m.is_finite() && d.max_m.is_finite() && d.min_m >= 0.0 && d.max_m > d.min_m) {
            return Err("[depth] needs 0 <= min_m < max_m".into());
        }
        let r = &self.imu.rotation;
        if !r.iter().flatten().all(|v| v.is_finite()) {
            return Err("[imu] rotation has a non-finite entry".into());
        }
        // R Rᵀ = I within a loose tolerance: hand-typed rotations carry few decimals.
        for i in 0..3 {
            for j in 0..3 {
                let dot: f64 = (0..3).map(|k| r[i][k] * r[j][k]).sum();
                let want = if i == j { 1.0 } else { 0.0 };
                if (dot - want).abs() > 1e-3 {
                    return Err(format!(
                        "[imu] rotation is not a rotation matrix (row {i} · row {j} = {dot})"
                    ));
                }
            }
        }
        if det3(r) < 0.0 {
            return Err("[imu] rotation has determinant -1 (a reflection)".into());
        }
        if !self.imu.time_offset_s.is_finite() {
            return Err("[imu] time_offset_s must be finite".into());
        }
        if !(self.imu.rate_hz.is_finite() && self.imu.rate_hz > 0.0) {
            return Err("[imu] rate_hz must be positive".into());
        }
        Ok(())
    }

    /// Writes the file as TOML.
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

    /// The IMU rotation and clock offset.
    pub fn imu_extrinsics(&self) -> ImuExtrinsics {
        ImuExtrinsics {
            imu_to_camera: self.imu.rotation,
            time_offset_s: self.imu.time_offset_s,
        }
    }
}

fn det3(r: &[[f64; 3]; 3]) -> f64 {
    r[0][0] * (r[1][1] * r[2][2] - r[1][2] * r[2][1])
        - r[0][1] * (r[1][0] * r[2][2] - r[1][2] * r[2][0])
        + r[0][2] * (r[1][0] * r[2][1] - r[1][1] * r[2][0])
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rgbd::fixtures::small_camera;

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
        // The documented example in docs/FORMAT.md parses.
        let doc = "[color]\nfx = 615.0\nfy = 615.0\ncx = 320.0\ncy = 240.0\nwidth = 640\nheight = 480\n\n[depth]\nscale_m = 0.001\nmin_m = 0.2\nmax_m = 10.0\n\n[imu]\nrotation = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]\ntime_offset_s = 0.0\nrate_hz = 200.0\n";
        assert_eq!(CameraFile::parse(doc, p).unwrap(), CameraFile::default());
    }
}
