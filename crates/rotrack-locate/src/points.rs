//! The 3D points file written beside the MOT results.
//!
//! CSV with the header `frame,id,u,v,depth_m,x,y,z,source`: the tracking pixel, its depth in metres
//! (0 when none), camera-frame XYZ in metres (x right, y down, z forward; zeros when no depth), and
//! where the point came from (`center`, `kept-offset`, `new-mask`, `held`, `no-depth`).

use std::io::Write;
use std::path::Path;

use rotrack_core::{PointSource, Result, TrackOutput};

/// The header line of the points file.
pub const POINTS_HEADER: &str = "frame,id,u,v,depth_m,x,y,z,source";

/// The config-file name of a point source.
pub fn source_name(source: PointSource) -> &'static str {
    match source {
        PointSource::Center => "center",
        PointSource::KeptOffset => "kept-offset",
        PointSource::NewMask => "new-mask",
        PointSource::Held => "held",
        PointSource::NoDepth => "no-depth",
        PointSource::DepthLayer => "depth-layer",
    }
}

/// One CSV row for a track that has a point, `None` otherwise.
pub fn format_point_row(t: &TrackOutput) -> Option<String> {
    let p = t.point?;
    Some(format!(
        "{},{},{:.2},{:.2},{:.4},{:.4},{:.4},{:.4},{}",
        t.frame,
        t.id,
        p.pixel.0,
        p.pixel.1,
        p.depth_m,
        p.xyz[0],
        p.xyz[1],
        p.xyz[2],
        source_name(p.source)
    ))
}

/// Writes the points of `tracks` (those that have one) to `path`, atomically: into
/// `<name>.tmp-<pid>-<n>` beside it, flushed, fsynced and renamed over `path`. On error nothing is
/// left under `path` and the temporary is removed ([`rotrack_io::write_atomic`]).
pub fn write_points_csv(path: &Path, tracks: &[TrackOutput]) -> Result<()> {
    rotrack_io::write_atomic(path, |w| {
        writeln!(w, "{POINTS_HEADER}")?;
        for row in tracks.iter().filter_map(format_point_row) {
            writeln!(w, "{row}")?;
        }
        Ok(())
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use rotrack_core::{BBox, TargetPoint};

    #[test]
    fn writes_header_and_rows_for_tracks_with_points() {
        let point = TargetPoint {
            pixel: (10.0, 20.5),
            depth_m: 2.0,
            xyz: [0.1, -0.2, 2.0],
            source: PointSource::KeptOffset,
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
        assert_eq!(text, "frame,id,u,v,depth_m,x,y,z,source\n3,9,10.00,20.50,2.0000,0.1000,-0.2000,2.0000,kept-offset\n");
        std::fs::remove_dir_all(&dir).unwrap();
        let msg = write_points_csv(Path::new("/nonexistent/dir/p.csv"), &tracks)
            .unwrap_err()
            .to_string();
        assert!(msg.contains("/nonexistent/dir/p.csv"), "{msg}");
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
}
