//! The report's plots (plotters, bitmap backend, embedded DejaVu font): `convergence.png` (each
//! trial's objective and the best so far) and `slices.png` (the objective against each key's
//! value).

use std::path::Path;

use plotters::prelude::*;
use rotrack_ablation::plots::{atomic_png, ensure_font, range};

use crate::error::{Result, TuneError};
use crate::space::Dist;
use crate::study::{Study, TrialRecord};
use crate::trial::TrialStatus;

fn err(path: &Path, e: impl std::fmt::Display) -> TuneError {
    TuneError::Write {
        path: path.display().to_string(),
        message: e.to_string(),
    }
}

const BLUE_: RGBColor = RGBColor(31, 119, 180);
const ORANGE: RGBColor = RGBColor(255, 127, 14);
const GREY: RGBColor = RGBColor(150, 150, 150);

/// What a trial plots at: its objective when complete, its last rung's when pruned, nothing when
/// it failed.
fn plotted(r: &TrialRecord) -> Option<f64> {
    match r.result.status {
        TrialStatus::Complete => r.result.objective,
        TrialStatus::Pruned => r.result.rung_objectives.last().copied(),
        TrialStatus::Failed => None,
    }
}

/// The points of a plot: (trial, x, objective or the last rung's, complete?).
fn points(study: &Study, x_of: impl Fn(&TrialRecord) -> Option<f64>) -> Vec<(f64, f64, bool)> {
    study
        .finished()
        .filter_map(|r| {
            let y = plotted(r)?;
            Some((x_of(r)?, y, r.result.status == TrialStatus::Complete))
        })
        .collect()
}

fn convergence(study: &Study, base: Option<f64>, path: &Path) -> Result<()> {
    let obj = study.plan.objective.name();
    let pts = points(study, |r| Some(r.result.id as f64));
    let mut best: Vec<(f64, f64)> = Vec::new();
    // A step line: flat until a trial beats it, then up at that trial.
    for &(x, y, complete) in &pts {
        match best.last().copied() {
            None if complete => best.push((x, y)),
            Some((_, b)) if complete && y > b => {
                best.push((x, b));
                best.push((x, y));
            }
            Some((_, b)) => best.push((x, b)),
            None => {}
        }
    }
    atomic_png(path, |tmp| {
        ensure_font();
        let root = BitMapBackend::new(tmp, (1000, 520)).into_drawing_area();
        root.fill(&WHITE).map_err(|e| err(path, e))?;
        let (y0, y1) = range(pts.iter().map(|p| p.1).chain(base));
        let x1 = study.plan.trials.max(2) as f64;
        let mut chart = ChartBuilder::on(&root)
            .caption(
                format!("{obj} per trial ({} sampler): dots complete, crosses pruned at their last rung", study.plan.sampler.name()),
                ("sans-serif", 18),
            )
            .margin(12)
            .x_label_area_size(42)
            .y_label_area_size(64)
            .build_cartesian_2d(-0.5..x1 - 0.5, y0..y1)
            .map_err(|e| err(path, e))?;
        chart
            .configure_mesh()
            .light_line_style(RGBColor(238, 238, 238))
            .x_desc("trial")
            .y_desc(obj)
            .x_label_formatter(&|x| format!("{x:.0}"))
            .label_style(("sans-serif", 14))
            .axis_desc_style(("sans-serif", 15))
            .draw()
            .map_err(|e| err(path, e))?;
        if let Some(b) = base {
            chart
                .draw_series(DashedLineSeries::new(
                    [(-0.5, b), (x1 - 0.5, b)],
                    8,
                    5,
                    GREY.stroke_width(2),
                ))
                .map_err(|e| err(path, e))?
                .label("base config")
                .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], GREY.stroke_width(2)));
        }
        chart
            .draw_series(LineSeries::new(
                best.iter().copied(),
                ORANGE.stroke_width(2),
            ))
            .map_err(|e| err(path, e))?
            .label("best so far")
            .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], ORANGE.stroke_width(2)));
        chart
            .draw_series(
                pts.iter()
                    .filter(|p| p.2)
                    .map(|p| Circle::new((p.0, p.1), 4, BLUE_.filled())),
            )
            .map_err(|e| err(path, e))?
            .label("complete")
            .legend(|(x, y)| Circle::new((x + 10, y), 4, BLUE_.filled()));
        chart
            .draw_series(
                pts.iter()
                    .filter(|p| !p.2)
                    .map(|p| Cross::new((p.0, p.1), 4, GREY.stroke_width(2))),
            )
            .map_err(|e| err(path, e))?
            .label("pruned (its last rung)")
            .legend(|(x, y)| Cross::new((x + 10, y), 4, GREY.stroke_width(2)));
        chart
            .configure_series_labels()
            .position(SeriesLabelPosition::LowerRight)
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK)
            .label_font(("sans-serif", 14))
            .draw()
            .map_err(|e| err(path, e))?;
        root.present().map_err(|e| err(path, e))
    })
}

fn slices(study: &Study, path: &Path) -> Result<()> {
    let obj = study.plan.objective.name();
    let params = &study.space.params;
    let cols = params.len().clamp(1, 3);
    let rows = params.len().div_ceil(cols).max(1);
    atomic_png(path, |tmp| {
        ensure_font();
        let root = BitMapBackend::new(tmp, (400 * cols as u32, 60 + 330 * rows as u32))
            .into_drawing_area();
        root.fill(&WHITE).map_err(|e| err(path, e))?;
        let root = root
            .titled(
                &format!(
                    "{obj} against each key (dots complete, crosses pruned; darker = later trial)"
                ),
                ("sans-serif", 18),
            )
            .map_err(|e| err(path, e))?;
        let areas = root.split_evenly((rows, cols));
        let n = study.plan.trials.max(1) as f64;
        for (k, (area, p)) in areas.iter().zip(params).enumerate() {
            let (log, labels): (bool, Option<Vec<String>>) = match &p.dist {
                Dist::LogUniform(..) => (true, None),
                Dist::Choice(c) => (
                    false,
                    Some(c.iter().map(crate::space::value_text).collect()),
                ),
                _ => (false, None),
            };
            let pts: Vec<(f64, f64, bool, f64)> = study
                .finished()
                .filter_map(|r| {
                    let y = plotted(r)?;
                    let v = &r.params[k].1;
                    let x = match (&p.dist, v) {
                        (Dist::Choice(c), v) => c.iter().position(|x| x == v)? as f64,
                        (_, toml::Value::Float(f)) => *f,
                        (_, toml::Value::Integer(i)) => *i as f64,
                        _ => return None,
                    };
                    let x = if log { x.log10() } else { x };
                    Some((
                        x,
                        y,
                        r.result.status == TrialStatus::Complete,
                        r.result.id as f64 / n,
                    ))
                })
                .collect();
            let (x0, x1) = match &p.dist {
                Dist::Choice(c) => (-0.5, c.len() as f64 - 0.5),
                Dist::Uniform(lo, hi) => range([*lo, *hi].into_iter()),
                Dist::LogUniform(lo, hi) => range([lo.log10(), hi.log10()].into_iter()),
                Dist::Int(lo, hi) => range([*lo as f64, *hi as f64].into_iter()),
            };
            let (y0, y1) = range(pts.iter().map(|q| q.1));
            let mut chart = ChartBuilder::on(area)
                .caption(&p.key, ("sans-serif", 15))
                .margin(10)
                .x_label_area_size(36)
                .y_label_area_size(56)
                .build_cartesian_2d(x0..x1, y0..y1)
                .map_err(|e| err(path, e))?;
            let labels_ref = labels.clone();
            let fmt = move |x: &f64| -> String {
                match &labels_ref {
                    Some(l) => {
                        let i = x.round();
                        if (x - i).abs() < 1e-6 && i >= 0.0 && (i as usize) < l.len() {
                            l[i as usize].clone()
                        } else {
                            String::new()
                        }
                    }
                    None if log => format!("{:.3}", 10f64.powf(*x)),
                    None => format!("{x:.3}")
                        .trim_end_matches('0')
                        .trim_end_matches('.')
                        .to_string(),
                }
            };
            chart
                .configure_mesh()
                .light_line_style(RGBColor(238, 238, 238))
                .x_labels(if labels.is_some() {
                    labels.as_ref().map_or(5, Vec::len)
                } else {
                    6
                })
                .x_label_formatter(&fmt)
                .y_desc(obj)
                .label_style(("sans-serif", 12))
                .axis_desc_style(("sans-serif", 13))
                .draw()
                .map_err(|e| err(path, e))?;
            let shade = |t: f64| {
                let c = (200.0 - 170.0 * t.clamp(0.0, 1.0)) as u8;
                RGBColor(c / 3, c / 2 + 20, c.saturating_add(40))
            };
            chart
                .draw_series(
                    pts.iter()
                        .filter(|q| q.2)
                        .map(|q| Circle::new((q.0, q.1), 4, shade(q.3).filled())),
                )
                .map_err(|e| err(path, e))?;
            chart
                .draw_series(
                    pts.iter()
                        .filter(|q| !q.2)
                        .map(|q| Cross::new((q.0, q.1), 4, GREY.stroke_width(2))),
                )
                .map_err(|e| err(path, e))?;
        }
        root.present().map_err(|e| err(path, e))
    })
}

/// Writes `convergence.png` and `slices.png` into the study's folder; returns their names.
pub fn write_plots(study: &Study, base: Option<f64>) -> Result<Vec<&'static str>> {
    convergence(study, base, &study.plan.out.join("convergence.png"))?;
    slices(study, &study.plan.out.join("slices.png"))?;
    Ok(vec!["convergence.png", "slices.png"])
}
