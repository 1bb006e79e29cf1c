//! The 3D points file written beside the MOT results.
//!
//! CSV with the header `frame,id,u,v,depth_m,x,y,z,source,sigma_m`: the tracking pixel, its depth
//! in metres (0 when none), camera-frame XYZ in metres (x right, y down, z forward; zeros when no
//! depth), where the point came from (`center`, `kept-offset`, `new-mask`, `held`, `predicted`,
//! `no-depth`, `depth-layer`), and its depth uncertainty, 1σ in metres (growing while the point
//! is held or predicted; [`TargetPoint::sigma_m`]). [`read_points_csv`] reads it back (for
//! `rotrack draw`), and also reads files written before `sigma_m` (header [`POINTS_HEADER_V1`],
//! σ 0).

use std::io::Write;
use std::path::Path;

use rotrack_core::{Error, PointSource, Result, TargetPoint, TrackOutput};

/// The header line of the points file.
pub const POINTS_HEADER: &str = "frame,id,u,v,depth_m,x,y,z,source,sigma_m";

/// The header of points files written before the uncertainty column (still read; σ 0).
pub const POINTS_HEADER_V1: &str = "frame,id,u,v,depth_m,x,y,z,source";

/// The file name of a point source ([`PointSource::name`]).
pub fn source_name(source: PointSource) -> &'static str {
    source.name()
}

/// The point source a file name names ([`source_name`]'s inverse).
pub fn source_of(name: &str) -> Option<PointSource> {
    PointSource::from_name(name)
}

/// One row of a points file.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PointRow {
    /// 1-based frame.
    pub frame: u32,
    /// Track id.
    pub id: u64,
    /// The point.
    pub point: TargetPoint,
    /// The 1-based line in the file.
    pub line: usize,
}

/// Reads a points file written by [`write_points_csv`] (a regular file of at most
/// [`MAX_TABLE_BYTES`](rotrack_core::fs::MAX_TABLE_BYTES)); errors name the file and line.
pub fn read_points_csv(path: &Path) -> Result<Vec<PointRow>> {
    let text = rotrack_core::fs::read_text_limited(path, rotrack_core::fs::MAX_TABLE_BYTES)?;
    parse_points_csv(&text, path)
}

/// Parses the text of a points file; `path` names it in errors (with the line). The header is
/// required; frames must be in `1..=`[`rotrack_source::MAX_SEQ_LENGTH`], numbers finite, sources
/// known.
pub fn parse_points_csv(text: &str, path: &Path) -> Result<Vec<PointRow>> {
    let mut rows = Vec::new();
    for_each_record(
        text,
        path,
        &[POINTS_HEADER, POINTS_HEADER_V1],
        |line, cols| {
            let frame: u32 = cols[0]
                .parse()
                .ok()
                .filter(|f| (1..=rotrack_source::MAX_SEQ_LENGTH).contains(f))
                .ok_or_else(|| {
                    Error::parse(
                        path,
                        line,
                        format!(
                            "frame must be a whole number in [1, {}], found `{}`",
                            rotrack_source::MAX_SEQ_LENGTH,
                            cols[0]
                        ),
                    )
                })?;
            let id: u64 = cols[1]
                .parse()
                .map_err(|_| Error::parse(path, line, format!("bad id `{}`", cols[1])))?;
            let mut v = [0.0f64; 6];
            for (k, name) in ["u", "v", "depth_m", "x", "y", "z"].iter().enumerate() {
                v[k] = cols[2 + k]
                    .parse::<f64>()
                    .ok()
                    .filter(|x| x.is_finite())
                    .ok_or_else(|| {
                        Error::parse(path, line, format!("bad {name} `{}`", cols[2 + k]))
                    })?;
            }
            let source = source_of(cols[8]).ok_or_else(|| {
                Error::parse(path, line, format!("unknown point source `{}`", cols[8]))
            })?;
            let sigma_m = match cols.get(9) {
                None => 0.0,
                Some(c) => c
                    .parse::<f64>()
                    .ok()
                    .filter(|x| x.is_finite() && *x >= 0.0)
                    .ok_or_else(|| Error::parse(path, line, format!("bad sigma_m `{c}`")))?,
            };
            rows.push(PointRow {
                frame,
                id,
                point: TargetPoint {
                    pixel: (v[0], v[1]),
                    depth_m: v[2],
                    xyz: [v[3], v[4], v[5]],
                    source,
                    sigma_m,
                },
                line,
            });
            Ok(())
        },
    )?;
    Ok(rows)
}

/// The records of a CSV text written by this crate (points, masks): a leading UTF-8 byte order
/// mark skipped, one of `headers` required on line 1 (the current layout first, then older ones
/// still read), blank lines skipped, every other line exactly as many comma-separated (trimmed)
/// fields as that header has, passed to `record` with its 1-based line number. Errors name `path`
/// and the line (a missing header names the current one).
pub(crate) fn for_each_record(
    text: &str,
    path: &Path,
    headers: &[&str],
    mut record: impl FnMut(usize, &[&str]) -> Result<()>,
) -> Result<()> {
    let mut lines = text
        .strip_prefix('\u{feff}')
        .unwrap_or(text)
        .lines()
        .enumerate();
    let first = lines.next().map(|(_, h)| h.trim());
    let Some(header) = headers.iter().find(|h| Some(**h) == first) else {
        return Err(Error::parse(
            path,
            1,
            format!("expected the header `{}`", headers[0]),
        ));
    };
    let fields = header.split(',').count();
    for (i, raw) in lines {
        let line = i + 1;
        let raw = raw.trim();
        if raw.is_empty() {
            continue;
        }
        let cols: Vec<&str> = raw.split(',').map(str::trim).collect();
        if cols.len() != fields {
            return Err(Error::parse(
                path,
                line,
                format!(
                    "expected {fields} comma-separated fields, found {}",
                    cols.len()
                ),
            ));
        }
        record(line, &cols)?;
    }
    Ok(())
}

/// One CSV row for a track that has a point, `None` otherwise.
pub fn format_point_row(t: &TrackOutput) -> Option<String> {
    let p = t.point?;
    Some(format!(
        "{},{},{:.2},{:.2},{:.4},{:.4},{:.4},{:.4},{},{:.4}",
        t.frame,
        t.id,
        p.pixel.0,
        p.pixel.1,
        p.depth_m,
        p.xyz[0],
        p.xyz[1],
        p.xyz[2],
        source_name(p.source),
        p.sigma_m
    ))
}

/// Writes the points of `tracks` (those that have one) to `path`, atomically: into
/// `<name>.tmp-<pid>-<n>` beside it, flushed, fsynced and renamed over `path`. On error nothing is
/// left under `path` and the temporary is removed ([`rotrack_mot::write_atomic`]).
pub fn write_points_csv(path: &Path, tracks: &[TrackOutput]) -> Result<()> {
    rotrack_mot::write_atomic(path, |w| {
        writeln!(w, "{POINTS_HEADER}")?;
        for row in tracks.iter().filter_map(format_point_row) {
            writeln!(w, "{row}")?;
        }
        Ok(())
    })
}

/// The points file written as frames finish (flat memory on long runs): rows go to a temporary that
/// replaces `path` on [`PointsWriter::commit`] ([`rotrack_mot::AtomicWriter`]).
pub struct PointsWriter {
    file: rotrack_mot::AtomicWriter,
}

impl PointsWriter {
    /// Starts `path` with the header line.
    pub fn create(path: &Path) -> Result<Self> {
        let mut file = rotrack_mot::AtomicWriter::create(path)?;
        file.write_with(|w| writeln!(w, "{POINTS_HEADER}"))?;
        Ok(PointsWriter { file })
    }

    /// Appends the points of `tracks` (those that have one).
    pub fn write(&mut self, tracks: &[TrackOutput]) -> Result<()> {
        self.file.write_with(|w| {
            for row in tracks.iter().filter_map(format_point_row) {
                writeln!(w, "{row}")?;
            }
            Ok(())
        })
    }

    /// Makes the file appear under its final name, complete.
    pub fn commit(self) -> Result<()> {
        self.file.commit()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rotrack_core::BBox;

    #[test]
    fn writes_header_and_rows_for_tracks_with_points() {
        let point = TargetPoint {
            pixel: (10.0, 20.5),
            depth_m: 2.0,
            xyz: [0.1, -0.2, 2.0],
            source: PointSource::KeptOffset,
            sigma_m: 0.0,
        };
        let tracks = [
            TrackOutput {
                frame: 3,
                id: 9,
                bbox: BBox::new(0.0, 0.0, 1.0, 1.0),
                score: 1.0,
                class_id: 0,
                det_index: None,
                point: Some(point),
            },
            TrackOutput {
                frame: 3,
                id: 10,
                bbox: BBox::new(0.0, 0.0, 1.0, 1.0),
                score: 1.0,
                class_id: 0,
                det_index: None,
                point: None,
            },
        ];
        let dir = std::env::temp_dir().join(format!("rotrack-points-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("points.csv");
        write_points_csv(&path, &tracks).unwrap();
        let text = std::fs::read_to_string(&path).unwrap();
        assert_eq!(text, "frame,id,u,v,depth_m,x,y,z,source,sigma_m\n3,9,10.00,20.50,2.0000,0.1000,-0.2000,2.0000,kept-offset,0.0000\n");
        // The streaming writer gives the same file, and nothing before its commit.
        let streamed = dir.join("streamed.csv");
        let mut w = PointsWriter::create(&streamed).unwrap();
        w.write(&tracks[..1]).unwrap();
        w.write(&tracks[1..]).unwrap();
        assert!(!streamed.exists());
        w.commit().unwrap();
        assert_eq!(std::fs::read_to_string(&streamed).unwrap(), text);
        std::fs::remove_dir_all(&dir).unwrap();
        let msg = write_points_csv(Path::new("/nonexistent/dir/p.csv"), &tracks)
            .unwrap_err()
            .to_string();
        assert!(msg.contains("/nonexistent/dir/p.csv"), "{msg}");
    }

    #[test]
    fn sigma_round_trips_and_old_files_read_with_none() {
        let p = Path::new("p.csv");
        let rows = parse_points_csv(
            "frame,id,u,v,depth_m,x,y,z,source,sigma_m\n4,2,1.00,2.00,3.0000,0.1,0.2,3.0,predicted,0.2500\n",
            p,
        )
        .unwrap();
        assert_eq!(rows[0].point.sigma_m, 0.25);
        assert_eq!(rows[0].point.source, PointSource::Predicted);
        let old = parse_points_csv(
            "frame,id,u,v,depth_m,x,y,z,source\n4,2,1.00,2.00,3.0000,0.1,0.2,3.0,held\n",
            p,
        )
        .unwrap();
        assert_eq!(old[0].point.sigma_m, 0.0);
        // A 9-field row under the new header, and a bad sigma, name the line.
        let short = parse_points_csv(
            "frame,id,u,v,depth_m,x,y,z,source,sigma_m\n4,2,1,2,3,0,0,3,held\n",
            p,
        )
        .unwrap_err()
        .to_string();
        assert!(short.contains("p.csv") && short.contains("10"), "{short}");
        for bad in ["-0.1", "nan", "x"] {
            let text =
                format!("frame,id,u,v,depth_m,x,y,z,source,sigma_m\n4,2,1,2,3,0,0,3,held,{bad}\n");
            let msg = parse_points_csv(&text, p).unwrap_err().to_string();
            assert!(
                msg.contains("sigma_m") && msg.contains(":2"),
                "{bad}: {msg}"
            );
        }
    }

    #[test]
    fn a_failed_write_leaves_no_file_and_no_temporary() {
        let dir = std::env::temp_dir().join(format!("rotrack-points-fail-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        // The final name is a non-empty folder, so the last step (the rename) fails.
        let path = dir.join("points.csv");
        std::fs::create_dir_all(path.join("x")).unwrap();
        let msg = write_points_csv(&path, &[]).unwrap_err().to_string();
        assert!(msg.contains("points.csv"), "{msg}");
        let names: Vec<String> = std::fs::read_dir(&dir)
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .collect();
        assert_eq!(names, ["points.csv"]);
        assert!(path.is_dir());
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn a_device_is_refused_before_reading() {
        let e = read_points_csv(Path::new("/dev/zero"))
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("/dev/zero") && e.contains("not a regular file"),
            "{e}"
        );
    }
}
