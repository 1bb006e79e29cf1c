//! The manifest stored beside each job's results file: what produced it and what the report needs.
//!
//! `results/<config>/<sequence>.txt` gets `results/<config>/<sequence>.manifest.json`, written
//! (atomically) after the results file. `resume` reuses a job only when its manifest parses, was
//! made from the same config (digest of the merged TOML), the same sequence folder and frame count and
//! the same frame-rate override, and the results file is complete (its size and row count match).

use std::path::{Path, PathBuf};

use rotrack_core::Warp;
use rotrack_pipeline::{FrameStats, StageTimings};
use serde::{Deserialize, Serialize};

/// The version of the manifest format.
pub const MANIFEST_VERSION: u32 = 1;

/// The manifest file of a results file (`<sequence>.txt` -> `<sequence>.manifest.json`).
pub fn manifest_path(results: &Path) -> PathBuf {
    let stem = results
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_default();
    results.with_file_name(format!("{stem}.manifest.json"))
}

/// The masks file of a results file (`<sequence>.txt` -> `<sequence>.masks.csv`, the format
/// `rotrack run` writes and `rotrack draw --masks` reads).
pub fn masks_path(results: &Path) -> PathBuf {
    let stem = results
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_default();
    results.with_file_name(format!("{stem}.masks.csv"))
}

/// The masks a reusable job's manifest vouches for: none when it says 0, else its masks file,
/// which must parse and hold that many; else why not.
pub fn read_masks(results: &Path, m: &JobManifest) -> Result<Vec<rotrack_core::TrackMask>, String> {
    if m.masks == 0 {
        return Ok(Vec::new());
    }
    let path = masks_path(results);
    let masks = rotrack_locate::read_masks_csv(&path)
        .map_err(|e| format!("masks file unreadable ({e})"))?;
    if masks.len() as u64 != m.masks {
        return Err(format!(
            "masks file {} is incomplete ({} masks; the manifest says {})",
            path.display(),
            masks.len(),
            m.masks
        ));
    }
    Ok(masks)
}

/// SHA-256 (hex) of a config's merged TOML (its `base` chain resolved, serialised with `toml`), so
/// that an edit to the config or to any file of its base chain changes it.
pub fn config_digest(path: &Path) -> Result<String, String> {
    let table = rotrack_pipeline::read_config_table(path).map_err(|e| e.to_string())?;
    let text = toml::to_string(&table).map_err(|e| format!("{}: {e}", path.display()))?;
    Ok(hex(&sha256(text.as_bytes())))
}

/// SHA-256 (hex) of an embedded config ([`crate::runner::EmbeddedConfigs`]): of its path and of
/// every embedded file (path and text), so that a change to any file its `base` chain may name
/// changes it.
pub fn embedded_digest(files: &[(&str, &str)], path: &str) -> String {
    let mut data = Vec::new();
    for (p, text) in std::iter::once((path, "")).chain(files.iter().copied()) {
        for part in [p, text] {
            data.extend_from_slice(&(part.len() as u64).to_le_bytes());
            data.extend_from_slice(part.as_bytes());
        }
    }
    hex(&sha256(&data))
}

/// SHA-256 of `data` (the `sha2` crate, which the model fetcher already uses).
pub fn sha256(data: &[u8]) -> [u8; 32] {
    use sha2::Digest;
    sha2::Sha256::digest(data).into()
}

fn hex(bytes: &[u8]) -> String {
    bytes.iter().map(|b| format!("{b:02x}")).collect()
}

/// The sequence folder as recorded (absolute when it can be resolved).
pub fn sequence_key(dir: &Path) -> String {
    std::fs::canonicalize(dir)
        .unwrap_or_else(|_| dir.to_path_buf())
        .display()
        .to_string()
}

/// Frame count of a sequence from its `seqinfo.ini` (`None` when unreadable).
pub fn sequence_frames(dir: &Path) -> Option<u32> {
    rotrack_io::SeqInfo::read(dir).ok().map(|i| i.seq_length)
}

/// What a job's results must match to be reused.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct JobKey {
    /// Config name.
    pub config: String,
    /// [`config_digest`] of the config file.
    pub config_digest: String,
    /// [`sequence_key`] of the sequence folder.
    pub sequence_dir: String,
    /// [`sequence_frames`] of the sequence.
    pub sequence_frames: Option<u32>,
    /// The plan's frame-rate override.
    pub frame_rate: Option<f64>,
}

/// Stage totals in nanoseconds.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct TimingsRecord {
    /// Frames timed.
    pub frames: u64,
    /// Detector, ns.
    pub detect_ns: u64,
    /// Motion compensation, ns.
    pub motion_ns: u64,
    /// Tracker, ns.
    pub track_ns: u64,
    /// 3D points, ns.
    pub locate_ns: u64,
}

impl From<&StageTimings> for TimingsRecord {
    fn from(t: &StageTimings) -> Self {
        let ns = |d: std::time::Duration| d.as_nanos().min(u64::MAX as u128) as u64;
        Self {
            frames: t.frames,
            detect_ns: ns(t.detect),
            motion_ns: ns(t.motion),
            track_ns: ns(t.track),
            locate_ns: ns(t.locate),
        }
    }
}

impl From<&TimingsRecord> for StageTimings {
    fn from(t: &TimingsRecord) -> Self {
        use std::time::Duration;
        Self {
            frames: t.frames,
            detect: Duration::from_nanos(t.detect_ns),
            motion: Duration::from_nanos(t.motion_ns),
            track: Duration::from_nanos(t.track_ns),
            locate: Duration::from_nanos(t.locate_ns),
        }
    }
}

/// A frame's warp.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum WarpRecord {
    /// The two rows of an affine map.
    Affine([[f64; 3]; 2]),
    /// A homography.
    Homography([[f64; 3]; 3]),
}

impl From<&Warp> for WarpRecord {
    fn from(w: &Warp) -> Self {
        match w {
            Warp::Affine(a) => WarpRecord::Affine(a.m),
            Warp::Homography(h) => WarpRecord::Homography(*h),
        }
    }
}

impl From<&WarpRecord> for Warp {
    fn from(w: &WarpRecord) -> Self {
        match w {
            WarpRecord::Affine(m) => Warp::Affine(rotrack_core::Affine2 { m: *m }),
            WarpRecord::Homography(h) => Warp::Homography(*h),
        }
    }
}

/// The manifest of one job.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct JobManifest {
    /// [`MANIFEST_VERSION`].
    pub version: u32,
    /// What produced the results.
    pub key: JobKey,
    /// Frames processed.
    pub frames: u32,
    /// Rows in the results file.
    pub rows: u64,
    /// Size of the results file in bytes.
    pub results_bytes: u64,
    /// Stage timings.
    pub timings: TimingsRecord,
    /// Frames on which motion compensation fell back to the identity.
    pub motion_failures: u64,
    /// Per-frame statistics.
    pub frame_stats: Vec<FrameStats>,
    /// Per-frame warps.
    pub warps: Vec<WarpRecord>,
    /// Per-frame warps before smoothing (absent in manifests written before they were kept).
    #[serde(default)]
    pub raw_warps: Vec<WarpRecord>,
    /// 3D target points `(frame, track id, xyz)`.
    pub points: Vec<(u32, u64, [f64; 3])>,
    /// The points paired with the sequence's true points, when it has `gt/points.csv` (absent in
    /// manifests written before they were kept).
    #[serde(default)]
    pub point_records: Vec<rotrack_eval::PointRecord>,
    /// Masks in the job's masks file ([`masks_path`]; 0, and no file, when the run did not
    /// segment; absent in manifests written before the masks were kept).
    #[serde(default)]
    pub masks: u64,
}

/// Rows (non-empty lines) and bytes of a results file.
pub fn count_rows(results: &Path) -> std::io::Result<(u64, u64)> {
    let bytes = std::fs::read(results)?;
    let rows = bytes
        .split(|&b| b == b'\n')
        .filter(|l| !l.iter().all(u8::is_ascii_whitespace))
        .count() as u64;
    Ok((rows, bytes.len() as u64))
}

/// The manifest of `results` if the job can be reused under `key`, else why not.
pub fn check_reuse(results: &Path, key: &JobKey) -> Result<JobManifest, String> {
    let mpath = manifest_path(results);
    if !results.is_file() {
        return Err(format!("no results file {}", results.display()));
    }
    let text = std::fs::read_to_string(&mpath)
        .map_err(|e| format!("no readable manifest {} ({e})", mpath.display()))?;
    let m: JobManifest = serde_json::from_str(&text)
        .map_err(|e| format!("manifest {} does not parse ({e})", mpath.display()))?;
    if m.version != MANIFEST_VERSION {
        return Err(format!(
            "manifest {} has version {}, not {MANIFEST_VERSION}",
            mpath.display(),
            m.version
        ));
    }
    if m.key.config_digest != key.config_digest {
        return Err("the config changed since the results were written".into());
    }
    if m.key.sequence_dir != key.sequence_dir {
        return Err(format!(
            "the results are of sequence {}, not {}",
            m.key.sequence_dir, key.sequence_dir
        ));
    }
    if m.key.sequence_frames != key.sequence_frames {
        return Err(format!(
            "the sequence had {:?} frames, now {:?}",
            m.key.sequence_frames, key.sequence_frames
        ));
    }
    if m.key.frame_rate != key.frame_rate {
        return Err(format!(
            "the frame-rate override was {:?}, now {:?}",
            m.key.frame_rate, key.frame_rate
        ));
    }
    let (rows, bytes) =
        count_rows(results).map_err(|e| format!("reading {}: {e}", results.display()))?;
    if rows != m.rows || bytes != m.results_bytes {
        return Err(format!(
            "results file {} is incomplete ({rows} rows, {bytes} bytes; the manifest says {} rows, {} bytes)",
            results.display(),
            m.rows,
            m.results_bytes
        ));
    }
    Ok(m)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sha256_matches_the_standard_vectors() {
        assert_eq!(
            hex(&sha256(b"")),
            "e3b0c44298fc1c149afbf4c8996fb92427ae41e4649b934ca495991b7852b855"
        );
        assert_eq!(
            hex(&sha256(b"abc")),
            "ba7816bf8f01cfea414140de5dae2223b00361a396177a9cb410ff61f20015ad"
        );
        assert_eq!(
            hex(&sha256(
                b"abcdbcdecdefdefgefghfghighijhijkijkljklmklmnlmnomnopnopq"
            )),
            "248d6a61d20638b8e5c026930c3e6039a33ce45964ff2167f6ecedd419db06c1"
        );
    }
}
