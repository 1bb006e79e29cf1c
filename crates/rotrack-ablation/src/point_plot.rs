//! The 3D point's error as a picture: for the records whose true point is hidden and for the
//! visible ones, the cumulative distribution of the error by point source (the share of records
//! within each distance), with the 90% line dashed, so that a source's tail shows where its curve
//! crosses it. `rotrack eval --point-plot` draws it from the records it scores.

use std::path::Path;

use rotrack_core::PointSource;
use rotrack_eval::{point_distance, PointRecord};

use crate::error::Result;
use crate::plots::{color, panel_grid, Line, LinePanel, GREY};

/// The farthest error plotted, metres: errors beyond it sit at the right edge's curve height.
pub const MAX_ERROR_M: f64 = 1.0;

/// Groups with fewer records than this get no curve (their share would be a handful of steps).
pub const MIN_RECORDS: usize = 5;

/// The empirical distribution of `errors` as a step curve over `[0, MAX_ERROR_M]`: `(x, share of
/// errors <= x)` at every error inside the range, starting at `(0, share at 0)` and ending at
/// `(MAX_ERROR_M, share within it)`. Empty for no errors.
pub fn cdf(errors: &[f64]) -> Vec<(f64, f64)> {
    let mut e: Vec<f64> = errors.iter().copied().filter(|v| v.is_finite()).collect();
    if e.is_empty() {
        return Vec::new();
    }
    e.sort_by(f64::total_cmp);
    let n = e.len() as f64;
    let at_zero = e.iter().take_while(|&&v| v <= 0.0).count();
    let mut out = vec![(0.0, at_zero as f64 / n)];
    let mut below = at_zero;
    for &v in e.iter().skip(at_zero).take_while(|&&v| v <= MAX_ERROR_M) {
        // A step: the share before this error, then after it.
        out.push((v, below as f64 / n));
        below += 1;
        out.push((v, below as f64 / n));
    }
    out.push((MAX_ERROR_M, below as f64 / n));
    out
}

/// One panel per truth (hidden, visible): a curve per point source with at least
/// [`MIN_RECORDS`] scored records, labelled with its count, and one for all the panel's records.
pub fn panels(records: &[PointRecord]) -> Vec<LinePanel> {
    [(true, "true point hidden"), (false, "true point visible")]
        .into_iter()
        .map(|(hidden, what)| {
            let mine: Vec<&PointRecord> = records
                .iter()
                .filter(|r| r.occluded == hidden && r.estimate.iter().all(|v| v.is_finite()))
                .collect();
            let mut lines = Vec::new();
            let all: Vec<f64> = mine.iter().map(|r| point_distance(r)).collect();
            if !all.is_empty() {
                let mut line = Line::new(format!("all ({})", all.len()), cdf(&all), GREY);
                line.width = 3;
                lines.push(line);
            }
            for (i, source) in PointSource::ALL.into_iter().enumerate() {
                let errors: Vec<f64> = mine
                    .iter()
                    .filter(|r| r.source == Some(source))
                    .map(|r| point_distance(r))
                    .collect();
                if errors.len() >= MIN_RECORDS {
                    let label = format!("{} ({})", source.name(), errors.len());
                    lines.push(Line::new(label, cdf(&errors), color(i)));
                }
            }
            LinePanel {
                title: format!("{what}: {} records", all.len()),
                y_desc: "share of records within the error".into(),
                lines,
                y_range: Some((0.0, 1.0)),
                x_range: Some((0.0, MAX_ERROR_M)),
                hlines: vec![(0.9, GREY)],
                x_desc: Some("3D error, m".into()),
            }
        })
        .collect()
}

/// Draws [`panels`] side by side into the PNG `path`, under `title`.
pub fn write_point_plot(path: &Path, title: &str, records: &[PointRecord]) -> Result<()> {
    panel_grid(path, title, &panels(records), 2, 420)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn rec(err: f64, occluded: bool, source: PointSource) -> PointRecord {
        PointRecord {
            frame: 1,
            id: 1,
            estimate: [err, 0.0, 2.0],
            truth: [0.0, 0.0, 2.0],
            occluded,
            source: Some(source),
            truth_id: 1,
            sigma_m: 0.1,
        }
    }

    #[test]
    fn the_distribution_steps_at_each_error_and_stops_at_the_range() {
        let c = cdf(&[0.2, 0.1, 1.5, 0.0]);
        assert_eq!(
            c,
            vec![
                (0.0, 0.25),
                (0.1, 0.25),
                (0.1, 0.5),
                (0.2, 0.5),
                (0.2, 0.75),
                (MAX_ERROR_M, 0.75)
            ]
        );
        assert!(cdf(&[]).is_empty());
        assert_eq!(cdf(&[f64::NAN, 2.0]), vec![(0.0, 0.0), (MAX_ERROR_M, 0.0)]);
    }

    #[test]
    fn sources_with_enough_records_get_a_curve() {
        let mut r: Vec<PointRecord> = (0..6)
            .map(|i| rec(0.05 * i as f64, true, PointSource::KeptOffset))
            .collect();
        r.extend((0..3).map(|_| rec(0.1, true, PointSource::Held)));
        r.extend((0..5).map(|_| rec(0.02, false, PointSource::Center)));
        let mut missing = rec(0.0, false, PointSource::NoDepth);
        missing.estimate = [f64::NAN; 3];
        r.push(missing);
        let p = panels(&r);
        let labels =
            |k: usize| -> Vec<String> { p[k].lines.iter().map(|l| l.label.clone()).collect() };
        assert_eq!(labels(0), ["all (9)", "kept-offset (6)"]);
        assert_eq!(labels(1), ["all (5)", "center (5)"]);
        assert!(p[0].title.contains("hidden") && p[1].title.contains("visible"));
        // The visible centre's five errors of 2 cm: all within 0.02 m.
        let centre = &p[1].lines[1].points;
        assert_eq!(centre.last(), Some(&(MAX_ERROR_M, 1.0)));
    }
}
