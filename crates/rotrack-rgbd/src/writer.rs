//! [`RgbdWriter`]: writes a sequence folder (`seqinfo.ini`, `camera.toml`, the streams, the images and
//! the optional ground truth) that [`RgbdSequence`](crate::RgbdSequence) reads back.

use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};

use rotrack_core::{Affine2, ColorImage, DepthImage, Detection, Error, ImuSample, Result};

use crate::camera::{CameraFile, ImageFiles, TimeUnit};
use crate::names::{
    depth_path, instances_path, CAMERA_FILE, DEPTH_DIR, IMU_FILE, IMU_HEADER, POINTS_HEADER,
    ROTATION_HEADER, TIMES_FILE,
};
use crate::truth::GtPoint;
use rotrack_mot::images::{save_color, save_depth};

/// A text file created on first use.
struct LazyFile {
    path: PathBuf,
    header: Option<&'static str>,
    w: Option<BufWriter<File>>,
}

impl LazyFile {
    fn new(path: PathBuf, header: Option<&'static str>) -> Self {
        LazyFile {
            path,
            header,
            w: None,
        }
    }

    /// Creates the file (and its header) unless already open.
    fn open(&mut self) -> Result<&mut BufWriter<File>> {
        let w = match self.w.take() {
            Some(w) => w,
            None => {
                if let Some(parent) = self.path.parent() {
                    std::fs::create_dir_all(parent).map_err(|e| Error::io(parent, e))?;
                }
                let f = File::create(&self.path).map_err(|e| Error::io(&self.path, e))?;
                let mut w = BufWriter::new(f);
                if let Some(h) = self.header {
                    writeln!(w, "{h}").map_err(|e| Error::io(&self.path, e))?;
                }
                w
            }
        };
        Ok(self.w.insert(w))
    }

    fn line(&mut self, text: std::fmt::Arguments<'_>) -> Result<()> {
        let path = self.path.clone();
        let w = self.open()?;
        w.write_fmt(text)
            .and_then(|()| w.write_all(b"\n"))
            .map_err(|e| Error::io(path, e))
    }

    fn flush(&mut self) -> Result<()> {
        match &mut self.w {
            Some(w) => w.flush().map_err(|e| Error::io(&self.path, e)),
            None => Ok(()),
        }
    }
}

/// Writes an RGB-D + IMU sequence folder; see the [module docs](crate::rgbd) for the call order.
///
/// The writer refuses what the reader would reject (non-finite values, times that do not increase,
/// frames out of order, images of the wrong size), so a finished folder always reads back.
pub struct RgbdWriter {
    dir: PathBuf,
    camera: CameraFile,
    im_ext: String,
    times: LazyFile,
    imu: LazyFile,
    det: LazyFile,
    gt: LazyFile,
    points: LazyFile,
    warps: LazyFile,
    rotation: LazyFile,
    next_frame: u32,
    last_frame_t: Option<f64>,
    last_imu_t: Option<f64>,
    seq_length: u32,
    name: String,
    frame_rate: f64,
}

impl std::fmt::Debug for RgbdWriter {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("RgbdWriter")
            .field("dir", &self.dir)
            .field("next_frame", &self.next_frame)
            .finish()
    }
}

impl RgbdWriter {
    /// Creates (or reuses) `dir`, writes `camera.toml` and a provisional `seqinfo.ini` (rewritten by
    /// [`Self::finish`] with the final `seqLength`), and creates `times.txt` and `imu.csv`. Colour frames
    /// are PNG (`imExt=.png`).
    ///
    /// The camera file is written as given (a stated distortion included: the images given to
    /// [`Self::write_frame`] are then the distorted camera images, which the reader undistorts),
    /// except for this writer's own layout: `[images]` is left out (images get the default names) and
    /// a declared `time_unit = "ns"` becomes `"s"` (times are written in seconds).
    pub fn create(dir: &Path, name: &str, frame_rate: f64, camera: &CameraFile) -> Result<Self> {
        if !(frame_rate.is_finite() && frame_rate > 0.0) {
            return Err(Error::parse(
                dir.join("seqinfo.ini"),
                0,
                format!("frameRate must be positive, got {frame_rate}"),
            ));
        }
        camera
            .check()
            .map_err(|m| Error::parse(dir.join(CAMERA_FILE), 0, m))?;
        // This writer's own layout: default image names, times in seconds.
        let mut camera = camera.clone();
        camera.images = ImageFiles::default();
        if camera.times.time_unit == TimeUnit::Ns {
            camera.times.time_unit = TimeUnit::S;
        }
        if camera.imu.time_unit == TimeUnit::Ns {
            camera.imu.time_unit = TimeUnit::S;
        }
        std::fs::create_dir_all(dir).map_err(|e| Error::io(dir, e))?;
        camera.write(&dir.join(CAMERA_FILE))?;
        let mut w = RgbdWriter {
            dir: dir.to_path_buf(),
            camera,
            im_ext: ".png".into(),
            times: LazyFile::new(dir.join(TIMES_FILE), None),
            imu: LazyFile::new(dir.join(IMU_FILE), Some(IMU_HEADER)),
            det: LazyFile::new(dir.join("det").join("det.txt"), None),
            gt: LazyFile::new(dir.join("gt").join("gt.txt"), None),
            points: LazyFile::new(dir.join("gt").join("points.csv"), Some(POINTS_HEADER)),
            warps: LazyFile::new(dir.join("gt").join("warps.txt"), None),
            rotation: LazyFile::new(dir.join("gt").join("rotation.csv"), Some(ROTATION_HEADER)),
            next_frame: 1,
            last_frame_t: None,
            last_imu_t: None,
            seq_length: 0,
            name: name.to_string(),
            frame_rate,
        };
        w.write_seqinfo()?;
        // Both streams exist even when empty, so the reader sees an RGB-D + IMU sequence.
        w.times.open()?;
        w.imu.open()?;
        Ok(w)
    }

    /// The sequence folder.
    pub fn dir(&self) -> &Path {
        &self.dir
    }

    /// The camera file written.
    pub fn camera(&self) -> &CameraFile {
        &self.camera
    }

    fn write_seqinfo(&self) -> Result<()> {
        let path = self.dir.join("seqinfo.ini");
        let text = format!(
            "[Sequence]\nname={}\nimDir=img1\nframeRate={}\nseqLength={}\nimWidth={}\nimHeight={}\nimExt={}\n",
            self.name, self.frame_rate, self.seq_length, self.camera.color.width, self.camera.color.height, self.im_ext
        );
        std::fs::write(&path, text).map_err(|e| Error::io(&path, e))
    }

    /// Writes frame `frame` (must be the next one: 1, 2, ...): its camera time `t` (seconds, strictly
    /// increasing) to `times.txt`, and the colour image (`img1/<frame:06>.png`) and depth image
    /// (`depth/<frame:06>.png`) when given. Images must have the camera file's size; depth is written
    /// with its raw values (use [`DepthCamera::scale_m`](crate::DepthCamera::scale_m) units).
    pub fn write_frame(
        &mut self,
        frame: u32,
        t: f64,
        color: Option<&ColorImage>,
        depth: Option<&DepthImage>,
    ) -> Result<()> {
        let times_path = self.dir.join(TIMES_FILE);
        if frame != self.next_frame {
            return Err(Error::frame(
                frame,
                format!(
                    "frames must be written in order; expected frame {}",
                    self.next_frame
                ),
            ));
        }
        if !t.is_finite() || self.last_frame_t.is_some_and(|p| t <= p) {
            return Err(Error::parse(
                &times_path,
                frame as usize,
                format!("frame {frame} time {t} does not increase"),
            ));
        }
        let (w, h) = (self.camera.color.width, self.camera.color.height);
        if let Some(c) = color {
            if (c.width, c.height) != (w, h) || c.data.len() != (w * h * 3) as usize {
                return Err(Error::frame(
                    frame,
                    format!(
                        "colour image is {}x{}, camera is {w}x{h}",
                        c.width, c.height
                    ),
                ));
            }
            let dir = self.dir.join("img1");
            std::fs::create_dir_all(&dir).map_err(|e| Error::io(&dir, e))?;
            save_color(&dir.join(format!("{frame:06}{}", self.im_ext)), c)?;
        }
        if let Some(d) = depth {
            if (d.width, d.height) != (w, h) || d.data.len() != (w * h) as usize {
                return Err(Error::frame(
                    frame,
                    format!("depth image is {}x{}, camera is {w}x{h}", d.width, d.height),
                ));
            }
            let dir = self.dir.join(DEPTH_DIR);
            std::fs::create_dir_all(&dir).map_err(|e| Error::io(&dir, e))?;
            save_depth(&depth_path(&self.dir, frame), d)?;
        }
        self.times.line(format_args!("{frame},{t}"))?;
        self.last_frame_t = Some(t);
        self.next_frame += 1;
        self.seq_length = frame;
        Ok(())
    }

    /// Appends one IMU sample (IMU clock, strictly increasing; gyro rad/s, accel m/s², IMU axes).
    pub fn write_imu(&mut self, s: &ImuSample) -> Result<()> {
        let path = self.dir.join(IMU_FILE);
        if !(s.t.is_finite() && s.gyro.iter().chain(&s.accel).all(|v| v.is_finite())) {
            return Err(Error::parse(
                &path,
                0,
                format!("IMU sample at t = {} has a non-finite value", s.t),
            ));
        }
        if let Some(p) = self.last_imu_t.filter(|&p| s.t <= p) {
            return Err(Error::parse(
                &path,
                0,
                format!("IMU time {} does not increase (previous {p})", s.t),
            ));
        }
        let [gx, gy, gz] = s.gyro;
        let [ax, ay, az] = s.accel;
        self.imu
            .line(format_args!("{},{gx},{gy},{gz},{ax},{ay},{az}", s.t))?;
        self.last_imu_t = Some(s.t);
        Ok(())
    }

    /// Appends a detection to `det/det.txt` (`frame,-1,left,top,width,height,score,-1,-1,-1`).
    pub fn write_detection(&mut self, frame: u32, d: &Detection) -> Result<()> {
        let [l, t, w, h] = d.bbox.tlwh();
        self.det.line(format_args!(
            "{frame},-1,{l},{t},{w},{h},{},-1,-1,-1",
            d.score
        ))
    }

    /// Appends a ground-truth box to `gt/gt.txt` (`frame,id,left,top,width,height,1,1,visibility`).
    pub fn write_gt_box(
        &mut self,
        frame: u32,
        id: u64,
        bbox: &rotrack_core::BBox,
        visibility: f64,
    ) -> Result<()> {
        let [l, t, w, h] = bbox.tlwh();
        self.gt.line(format_args!(
            "{frame},{id},{l},{t},{w},{h},1,1,{visibility}"
        ))
    }

    /// Appends a ground-truth 3D point to `gt/points.csv`.
    pub fn write_point(&mut self, p: &GtPoint) -> Result<()> {
        let [x, y, z] = p.xyz;
        let (u, v) = p.uv;
        self.points.line(format_args!(
            "{},{},{x},{y},{z},{u},{v},{}",
            p.frame, p.id, p.visibility
        ))
    }

    /// Appends the true warp into `frame` to `gt/warps.txt` (GMC-file row `frame - 1`; write frame 1
    /// as the identity and frames in order).
    pub fn write_warp(&mut self, frame: u32, a: &Affine2) -> Result<()> {
        let m = &a.m;
        self.warps.line(format_args!(
            "{}\t{}\t{}\t{}\t{}\t{}\t{}",
            frame.saturating_sub(1),
            m[0][0],
            m[0][1],
            m[0][2],
            m[1][0],
            m[1][1],
            m[1][2]
        ))
    }

    /// Appends the true camera rotation from frame `frame - 1` to `frame` to `gt/rotation.csv`
    /// (`v_k = R v_{k-1}`, row-major; frame 1 is the identity).
    pub fn write_rotation(&mut self, frame: u32, r: &[[f64; 3]; 3]) -> Result<()> {
        self.rotation.line(format_args!(
            "{frame},{},{},{},{},{},{},{},{},{}",
            r[0][0], r[0][1], r[0][2], r[1][0], r[1][1], r[1][2], r[2][0], r[2][1], r[2][2]
        ))
    }

    /// Writes `gt/instances/<frame:06>.png`: per-pixel gt ids (0 = background), camera-sized, row-major.
    pub fn write_instances(&mut self, frame: u32, ids: &[u16]) -> Result<()> {
        let (w, h) = (self.camera.color.width, self.camera.color.height);
        if ids.len() != (w * h) as usize {
            return Err(Error::frame(
                frame,
                format!("instance image has {} pixels, camera is {w}x{h}", ids.len()),
            ));
        }
        let path = instances_path(&self.dir, frame);
        if let Some(parent) = path.parent() {
            std::fs::create_dir_all(parent).map_err(|e| Error::io(parent, e))?;
        }
        save_depth(
            &path,
            &DepthImage {
                width: w,
                height: h,
                data: ids.to_vec(),
                scale_m: 1.0,
            },
        )
    }

    /// Flushes every file and rewrites `seqinfo.ini` with `seqLength` = the frames written.
    pub fn finish(mut self) -> Result<()> {
        for f in [
            &mut self.times,
            &mut self.imu,
            &mut self.det,
            &mut self.gt,
            &mut self.points,
            &mut self.warps,
            &mut self.rotation,
        ] {
            f.flush()?;
        }
        self.write_seqinfo()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::fixtures::{sample, scratch, small_camera};
    use rotrack_source::SeqInfo;

    #[test]
    fn writer_refuses_what_the_reader_rejects() {
        let dir = scratch("writer");
        let mut w = RgbdWriter::create(&dir, "W", 30.0, &small_camera()).unwrap();
        w.write_imu(&sample(0.0)).unwrap();
        assert!(w.write_imu(&sample(0.0)).is_err());
        assert!(w
            .write_imu(&ImuSample {
                t: 1.0,
                gyro: [f64::NAN, 0.0, 0.0],
                accel: [0.0; 3]
            })
            .is_err());
        assert!(w.write_frame(2, 0.0, None, None).is_err());
        w.write_frame(1, 0.0, None, None).unwrap();
        assert!(w.write_frame(2, 0.0, None, None).is_err());
        let bad = DepthImage {
            width: 3,
            height: 3,
            data: vec![0; 9],
            scale_m: 0.001,
        };
        assert!(w.write_frame(2, 0.1, None, Some(&bad)).is_err());
        w.finish().unwrap();
        assert_eq!(SeqInfo::read(&dir).unwrap().seq_length, 1);
        let _ = std::fs::remove_dir_all(&dir);
    }
}
