//! The simulator's ground-truth files under `gt/`: 3D target points (`points.csv`), frame-to-frame
//! camera rotations (`rotation.csv`) and GMC warps (`warps.txt`).

use std::path::Path;

use rotrack_core::{Affine2, Error, Result};

use crate::csv::{expect_header, whole, CsvLines};
use crate::names::{POINTS_HEADER, ROTATION_HEADER};

/// One row of `gt/points.csv`: a ground-truth 3D target point.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GtPoint {
    /// 1-based frame.
    pub frame: u32,
    /// Ground-truth id.
    pub id: u64,
    /// Camera-frame position (x right, y down, z forward), metres.
    pub xyz: [f64; 3],
    /// Its projection in pixels.
    pub uv: (f64, f64),
    /// Visible fraction of the target, 0..1.
    pub visibility: f64,
}

/// Reads `gt/points.csv`.
pub fn read_points(path: &Path) -> Result<Vec<GtPoint>> {
    let mut csv = CsvLines::open(path)?;
    expect_header(&mut csv, POINTS_HEADER)?;
    let mut out = Vec::new();
    while let Some((line, text)) = csv.next_line()? {
        let v = csv.numbers(
            line,
            &text,
            &["frame", "id", "x", "y", "z", "u", "v", "visibility"],
        )?;
        out.push(GtPoint {
            frame: whole(&csv.path, line, v[0], "frame")? as u32,
            id: whole(&csv.path, line, v[1], "id")?,
            xyz: [v[2], v[3], v[4]],
            uv: (v[5], v[6]),
            visibility: v[7],
        });
    }
    Ok(out)
}

/// Reads `gt/rotation.csv` into `(frame, R)` rows (`v_k = R v_{k-1}`, row-major).
pub fn read_rotations(path: &Path) -> Result<Vec<(u32, [[f64; 3]; 3])>> {
    let mut csv = CsvLines::open(path)?;
    expect_header(&mut csv, ROTATION_HEADER)?;
    let mut out = Vec::new();
    while let Some((line, text)) = csv.next_line()? {
        let v = csv.numbers(
            line,
            &text,
            &[
                "frame", "r00", "r01", "r02", "r10", "r11", "r12", "r20", "r21", "r22",
            ],
        )?;
        let frame = whole(&csv.path, line, v[0], "frame")? as u32;
        out.push((
            frame,
            [[v[1], v[2], v[3]], [v[4], v[5], v[6]], [v[7], v[8], v[9]]],
        ));
    }
    Ok(out)
}

/// The smallest size of a warp's 2x2 determinant [`read_warps`] accepts (a warp that shrinks an area
/// a millionfold is not a camera motion between two frames, and its inverse would blow up).
pub const MIN_WARP_DET: f64 = 1e-6;
/// The largest size of a warp's 2x2 determinant [`read_warps`] accepts.
pub const MAX_WARP_DET: f64 = 1e6;
/// The largest shift of a warp in pixels [`read_warps`] accepts.
pub const MAX_WARP_SHIFT: f64 = 1e6;

/// Reads a GMC-file (`index<TAB>h00<TAB>h01<TAB>h02<TAB>h10<TAB>h11<TAB>h12`, e.g. `gt/warps.txt`).
/// Row `i` is the warp into frame `i + 1`. Every warp must be finite and invertible: the size of
/// its 2x2 determinant within [`MIN_WARP_DET`]..=[`MAX_WARP_DET`] and its shift within
/// [`MAX_WARP_SHIFT`] px, else the error names the file and line.
pub fn read_warps(path: &Path) -> Result<Vec<Affine2>> {
    let mut csv = CsvLines::open(path)?;
    let mut out = Vec::new();
    while let Some((line, text)) = csv.next_line()? {
        let joined = text.split_whitespace().collect::<Vec<_>>().join(",");
        let v = csv.numbers(
            line,
            &joined,
            &["index", "h00", "h01", "h02", "h10", "h11", "h12"],
        )?;
        if v[0] != out.len() as f64 {
            return Err(Error::parse(
                path,
                line,
                format!("expected index {}, found `{}`", out.len(), v[0]),
            ));
        }
        let det = v[1] * v[5] - v[2] * v[4];
        if !(MIN_WARP_DET..=MAX_WARP_DET).contains(&det.abs())
            || v[3].abs() > MAX_WARP_SHIFT
            || v[6].abs() > MAX_WARP_SHIFT
        {
            return Err(Error::parse(
                path,
                line,
                format!(
                    "warp {} is not a usable image motion: the determinant of its 2x2 part is \
                     {det} (must be between {MIN_WARP_DET} and {MAX_WARP_DET} in size) and its \
                     shift ({}, {}) must be within {MAX_WARP_SHIFT} px",
                    out.len(),
                    v[3],
                    v[6]
                ),
            ));
        }
        out.push(Affine2::new([v[1], v[2], v[3], v[4], v[5], v[6]]));
    }
    Ok(out)
}
