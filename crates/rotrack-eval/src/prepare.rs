//! MOTChallenge preprocessing (TrackEval's `MotChallenge2DBox.get_preprocessed_seq_data`): per
//! frame IoU similarities, removal of tracker boxes matched to distractors, removal of ignored gt,
//! and relabelling of ids to contiguous indices.

use std::collections::BTreeMap;

use crate::error::{EvalError, Result};
use crate::input::{class_of, Benchmark, BoxRow, SequenceInput};
use crate::matching::Matcher;
use rayon::prelude::*;

/// TrackEval's `np.finfo('float').eps`, used in its threshold comparisons.
pub(crate) const EPS: f64 = f64::EPSILON;

/// One frame after preprocessing.
#[derive(Debug, Clone, Default)]
pub struct FrameData {
    /// Ground-truth ids, relabelled to `0..num_gt_ids`.
    pub gt_ids: Vec<u32>,
    /// Tracker ids, relabelled to `0..num_tracker_ids`.
    pub tracker_ids: Vec<u32>,
    /// IoU of every (gt, tracker) pair, row-major `gt_ids.len() x tracker_ids.len()`.
    pub similarity: Vec<f64>,
}

impl FrameData {
    /// The IoU of gt `g` and tracker `t` (indices into this frame's lists).
    #[inline]
    pub fn sim(&self, g: usize, t: usize) -> f64 {
        self.similarity[g * self.tracker_ids.len() + t]
    }
}

/// A sequence ready for the metrics: what TrackEval calls the preprocessed `data`.
#[derive(Debug, Clone, Default)]
pub struct PreparedSequence {
    /// The sequence name.
    pub name: String,
    /// One entry per frame `1..=seq_length`.
    pub frames: Vec<FrameData>,
    /// Distinct gt ids after preprocessing.
    pub num_gt_ids: usize,
    /// Distinct tracker ids after preprocessing.
    pub num_tracker_ids: usize,
    /// Gt boxes after preprocessing.
    pub num_gt_dets: usize,
    /// Tracker boxes after preprocessing.
    pub num_tracker_dets: usize,
    /// The rules that were applied.
    pub benchmark: Option<Benchmark>,
}

/// IoU of two `[left, top, width, height]` boxes as TrackEval computes it (continuous areas; 0 when
/// either box or the union has no area).
pub fn box_iou(a: &[f64; 4], b: &[f64; 4]) -> f64 {
    let (ax2, ay2) = (a[0] + a[2], a[1] + a[3]);
    let (bx2, by2) = (b[0] + b[2], b[1] + b[3]);
    let iw = (ax2.min(bx2) - a[0].max(b[0])).max(0.0);
    let ih = (ay2.min(by2) - a[1].max(b[1])).max(0.0);
    // Most pairs of a frame do not overlap: 0 without the areas (the same +0.0 the division
    // below gives, or the degenerate-box 0).
    if iw == 0.0 || ih == 0.0 {
        return 0.0;
    }
    let inter = iw * ih;
    let area_a = (ax2 - a[0]) * (ay2 - a[1]);
    let area_b = (bx2 - b[0]) * (by2 - b[1]);
    let union = area_a + area_b - inter;
    if area_a <= EPS || area_b <= EPS || union <= EPS {
        return 0.0;
    }
    inter / union
}

fn by_frame(rows: &[BoxRow], seq_length: u32) -> Vec<Vec<&BoxRow>> {
    let mut frames: Vec<Vec<&BoxRow>> = vec![Vec::new(); seq_length as usize];
    for r in rows {
        // Rows were checked against seq_length by `check_rows`; guard anyway.
        if let Some(f) = frames.get_mut(r.frame as usize - 1) {
            f.push(r);
        }
    }
    frames
}

/// One frame's preprocessing: the IoU of every (gt, tracker) pair, tracker boxes matched to a
/// distractor removed, ignored gt removed; the kept boxes and their similarities.
fn prepare_frame<'r>(
    gts: &[&'r BoxRow],
    trks: &[&'r BoxRow],
    benchmark: Benchmark,
    matcher: &mut Matcher,
    pairs: &mut Vec<(usize, usize)>,
) -> (Vec<&'r BoxRow>, Vec<&'r BoxRow>, Vec<f64>) {
    let (g, k) = (gts.len(), trks.len());
    // The tracker boxes side by side (one cache line per two), each gt box against them.
    let trk_boxes: Vec<[f64; 4]> = trks.iter().map(|r| r.tlwh).collect();
    let mut raw_sim = Vec::with_capacity(g * k);
    for gr in gts {
        let a = gr.tlwh;
        raw_sim.extend(trk_boxes.iter().map(|b| box_iou(&a, b)));
    }
    // Tracker boxes matched (IoU >= 0.5) to a distractor gt box are removed. Only a frame with a
    // distractor can lose one, so the matching runs only there (the same boxes go either way).
    let mut remove = vec![false; k];
    let distractor = |r: &BoxRow| class_of(r).is_some_and(|cl| benchmark.is_distractor(cl));
    if benchmark != Benchmark::Mot15 && g > 0 && k > 0 && gts.iter().any(|r| distractor(r)) {
        let scores: Vec<f64> = raw_sim
            .iter()
            .map(|&s| if s < 0.5 - EPS { 0.0 } else { s })
            .collect();
        matcher.max_weight(&scores, g, k, EPS, pairs);
        for &(r, c) in pairs.iter() {
            if distractor(gts[r]) {
                remove[c] = true;
            }
        }
    }
    let keep_gt: Vec<usize> = (0..g).filter(|&i| benchmark.keeps_gt(gts[i])).collect();
    let keep_trk: Vec<usize> = (0..k).filter(|&j| !remove[j]).collect();
    let mut sim = Vec::with_capacity(keep_gt.len() * keep_trk.len());
    for &i in &keep_gt {
        for &j in &keep_trk {
            sim.push(raw_sim[i * k + j]);
        }
    }
    (
        keep_gt.iter().map(|&i| gts[i]).collect(),
        keep_trk.iter().map(|&j| trks[j]).collect(),
        sim,
    )
}

/// Applies the MOTChallenge preprocessing of `benchmark` to one sequence.
///
/// For MOT17/MOT20 rules every gt class must be one TrackEval knows (1..=13); TrackEval checks this
/// only on frames that have both gt and tracker boxes, this refuses any such row.
pub fn prepare(input: &SequenceInput, benchmark: Benchmark) -> Result<PreparedSequence> {
    if benchmark != Benchmark::Mot15 {
        if let Some(r) = input
            .gt
            .iter()
            .find(|r| class_of(r).is_none_or(|c| !(1..=13).contains(&c)))
        {
            return Err(EvalError::parse(
                &input.gt_path,
                r.line,
                format!(
                    "gt class {:?} is not a MOTChallenge class (1..=13) under {benchmark:?} rules; \
                     MOT15-style gt needs the mot15 rules",
                    r.class
                ),
            ));
        }
    }
    let gt_frames = by_frame(&input.gt, input.seq_length);
    let trk_frames = by_frame(&input.results, input.seq_length);

    // Each frame on its own (in parallel; collected in frame order, so the result does not
    // depend on the thread count).
    type Kept<'r> = (Vec<&'r BoxRow>, Vec<&'r BoxRow>, Vec<f64>);
    let kept: Vec<Kept<'_>> = gt_frames
        .par_iter()
        .zip(&trk_frames)
        .map_init(
            || (Matcher::default(), Vec::new()),
            |(matcher, pairs), (gts, trks)| prepare_frame(gts, trks, benchmark, matcher, pairs),
        )
        .collect();

    // Relabelling maps: sorted distinct ids that survive preprocessing (np.unique order).
    let mut gt_map: BTreeMap<u64, u32> = BTreeMap::new();
    let mut trk_map: BTreeMap<u64, u32> = BTreeMap::new();
    for (gts, trks, _) in &kept {
        gts.iter().for_each(|r| {
            gt_map.insert(r.id, 0);
        });
        trks.iter().for_each(|r| {
            trk_map.insert(r.id, 0);
        });
    }
    for (i, v) in gt_map.values_mut().enumerate() {
        *v = i as u32;
    }
    for (i, v) in trk_map.values_mut().enumerate() {
        *v = i as u32;
    }
    let mut out = PreparedSequence {
        name: input.name.clone(),
        frames: Vec::with_capacity(kept.len()),
        num_gt_ids: gt_map.len(),
        num_tracker_ids: trk_map.len(),
        num_gt_dets: 0,
        num_tracker_dets: 0,
        benchmark: Some(benchmark),
    };
    for (gts, trks, similarity) in kept {
        out.num_gt_dets += gts.len();
        out.num_tracker_dets += trks.len();
        out.frames.push(FrameData {
            gt_ids: gts.iter().map(|r| gt_map[&r.id]).collect(),
            tracker_ids: trks.iter().map(|r| trk_map[&r.id]).collect(),
            similarity,
        });
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn iou_is_continuous() {
        // Half-overlapping 10x10 boxes: 50 / 150 (the +1 convention would give 0.375 on corners).
        let v = box_iou(&[0.0, 0.0, 10.0, 10.0], &[5.0, 0.0, 10.0, 10.0]);
        assert!((v - 1.0 / 3.0).abs() < 1e-12, "{v}");
        assert_eq!(box_iou(&[0.0, 0.0, 0.0, 10.0], &[0.0, 0.0, 0.0, 10.0]), 0.0);
        assert_eq!(box_iou(&[0.0, 0.0, 1.0, 1.0], &[5.0, 5.0, 1.0, 1.0]), 0.0);
    }

    fn row(frame: u32, id: u64, x: f64, conf: f64, class: f64) -> BoxRow {
        BoxRow {
            conf,
            class: Some(class),
            visibility: Some(1.0),
            ..BoxRow::new(frame, id, [x, 0.0, 10.0, 10.0])
        }
    }

    #[test]
    fn mot17_removes_tracker_boxes_on_distractors_and_ignored_gt() {
        let gt = vec![
            row(1, 1, 0.0, 1.0, 1.0),   // pedestrian, kept
            row(1, 2, 50.0, 1.0, 7.0),  // static person: a distractor
            row(1, 3, 100.0, 0.0, 1.0), // pedestrian with conf 0: ignored
        ];
        let res = vec![
            BoxRow::new(1, 10, [0.0, 0.0, 10.0, 10.0]),
            BoxRow::new(1, 11, [51.0, 0.0, 10.0, 10.0]),
            BoxRow::new(1, 12, [100.0, 0.0, 10.0, 10.0]),
        ];
        let input = SequenceInput::new("MOT17-XX", 1, gt, res).unwrap();
        let p = prepare(&input, Benchmark::Mot17).unwrap();
        // Track 11 sat on the distractor and is gone; track 12 on the conf-0 gt stays (an FP).
        assert_eq!(p.num_gt_dets, 1);
        assert_eq!(p.num_tracker_dets, 2);
        assert_eq!(p.frames[0].tracker_ids, vec![0, 1]);
        let m15 = prepare(&input, Benchmark::Mot15).unwrap();
        assert_eq!((m15.num_gt_dets, m15.num_tracker_dets), (2, 3));
    }

    #[test]
    fn mot17_rules_refuse_unknown_gt_classes() {
        let gt = vec![row(1, 1, 0.0, 1.0, -1.0)];
        let input = SequenceInput::new("s", 1, gt, vec![]).unwrap();
        let e = prepare(&input, Benchmark::Mot17).unwrap_err().to_string();
        assert!(e.contains("<gt>") && e.contains("class"), "{e}");
        assert!(prepare(&input, Benchmark::Mot15).is_ok());
    }
}
