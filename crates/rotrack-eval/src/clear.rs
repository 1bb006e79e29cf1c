//! CLEAR MOT (Bernardin and Stiefelhagen 2008) with TrackEval's conventions (`metrics/clear.py`):
//! IoU threshold 0.5, matching that first keeps the previous frame's pairs and then maximises total
//! IoU, ID switches counted against the last tracker id a gt object had (any number of frames ago),
//! MT above 80 % of its frames tracked, ML below 20 %, and a fragmentation for every restart of
//! tracking after the first.

use serde::Serialize;

use crate::matching::Matcher;
use crate::prepare::{PreparedSequence, EPS};

/// Summable CLEAR counts of a sequence (or of several, by [`ClearCounts::add`]).
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize)]
pub struct ClearCounts {
    /// Matched gt boxes.
    pub tp: u64,
    /// Missed gt boxes.
    pub fn_: u64,
    /// Unmatched tracker boxes.
    pub fp: u64,
    /// Identity switches.
    pub idsw: u64,
    /// Mostly tracked gt objects.
    pub mt: u64,
    /// Partially tracked gt objects.
    pub pt: u64,
    /// Mostly lost gt objects.
    pub ml: u64,
    /// Fragmentations.
    pub frag: u64,
    /// Sum of the IoU of the matches.
    pub motp_sum: f64,
    /// TrackEval returns from a sequence without gt boxes before computing the ratios, so MOTA and
    /// its kin stay 0 there (instead of `-FP`); this flag keeps that.
    pub ratios_zero: bool,
}

impl ClearCounts {
    /// Adds another sequence's counts (TrackEval's `combine_sequences`: sums, ratios recomputed).
    pub fn add(&mut self, o: &ClearCounts) {
        self.tp += o.tp;
        self.fn_ += o.fn_;
        self.fp += o.fp;
        self.idsw += o.idsw;
        self.mt += o.mt;
        self.pt += o.pt;
        self.ml += o.ml;
        self.frag += o.frag;
        self.motp_sum += o.motp_sum;
        self.ratios_zero = false;
    }

    fn gt_dets(&self) -> f64 {
        (self.tp + self.fn_).max(1) as f64
    }

    /// MOTA as a fraction: `(TP - FP - IDSW) / max(1, TP + FN)`.
    pub fn mota(&self) -> f64 {
        if self.ratios_zero {
            return 0.0;
        }
        (self.tp as f64 - self.fp as f64 - self.idsw as f64) / self.gt_dets()
    }

    /// MODA as a fraction: `(TP - FP) / max(1, TP + FN)`.
    pub fn moda(&self) -> f64 {
        if self.ratios_zero {
            return 0.0;
        }
        (self.tp as f64 - self.fp as f64) / self.gt_dets()
    }

    /// MOTP: the mean IoU of the matches.
    pub fn motp(&self) -> f64 {
        if self.ratios_zero {
            return 0.0;
        }
        self.motp_sum / self.tp.max(1) as f64
    }

    /// Detection recall `TP / max(1, TP + FN)`.
    pub fn recall(&self) -> f64 {
        if self.ratios_zero {
            return 0.0;
        }
        self.tp as f64 / self.gt_dets()
    }

    /// Detection precision `TP / max(1, TP + FP)`.
    pub fn precision(&self) -> f64 {
        if self.ratios_zero {
            return 0.0;
        }
        self.tp as f64 / (self.tp + self.fp).max(1) as f64
    }
}

/// The IoU a pair needs to match.
const THRESHOLD: f64 = 0.5;

/// CLEAR MOT counts of one prepared sequence.
pub fn eval_clear(seq: &PreparedSequence) -> ClearCounts {
    let mut res = ClearCounts::default();
    if seq.num_tracker_dets == 0 {
        res.fn_ = seq.num_gt_dets as u64;
        res.ml = seq.num_gt_ids as u64;
        return res;
    }
    if seq.num_gt_dets == 0 {
        res.fp = seq.num_tracker_dets as u64;
        res.ratios_zero = true;
        return res;
    }
    let n = seq.num_gt_ids;
    let mut gt_id_count = vec![0u32; n];
    let mut gt_matched_count = vec![0u32; n];
    let mut gt_frag_count = vec![0u32; n];
    // The last tracker id each gt object was matched to (for counting switches), and the one it was
    // matched to on the previous evaluated frame (for keeping matches).
    let mut prev_tracker: Vec<Option<u32>> = vec![None; n];
    let mut prev_step_tracker: Vec<Option<u32>> = vec![None; n];
    let mut prev_step_set: Vec<usize> = Vec::new();

    let mut matcher = Matcher::default();
    let mut pairs = Vec::new();
    let mut score = Vec::new();
    for f in &seq.frames {
        let (g, k) = (f.gt_ids.len(), f.tracker_ids.len());
        // TrackEval skips such frames before it resets the previous-frame matches; so do we.
        if g == 0 {
            res.fp += k as u64;
            continue;
        }
        if k == 0 {
            res.fn_ += g as u64;
            for &gid in &f.gt_ids {
                gt_id_count[gid as usize] += 1;
            }
            continue;
        }
        score.clear();
        for (i, &gid) in f.gt_ids.iter().enumerate() {
            let prev = prev_step_tracker[gid as usize];
            for (j, &tid) in f.tracker_ids.iter().enumerate() {
                let s = f.sim(i, j);
                let v = if s < THRESHOLD - EPS {
                    0.0
                } else if prev == Some(tid) {
                    1000.0 + s
                } else {
                    s
                };
                score.push(v);
            }
        }
        matcher.max_weight(&score, g, k, EPS, &mut pairs);

        for &gid in &f.gt_ids {
            gt_id_count[gid as usize] += 1;
        }
        let was_tracked: Vec<bool> = pairs
            .iter()
            .map(|&(i, _)| prev_step_tracker[f.gt_ids[i] as usize].is_some())
            .collect();
        for &x in &prev_step_set {
            prev_step_tracker[x] = None;
        }
        prev_step_set.clear();
        for (&(i, j), was) in pairs.iter().zip(was_tracked) {
            let gid = f.gt_ids[i] as usize;
            let tid = f.tracker_ids[j];
            if prev_tracker[gid].is_some_and(|p| p != tid) {
                res.idsw += 1;
            }
            gt_matched_count[gid] += 1;
            prev_tracker[gid] = Some(tid);
            prev_step_tracker[gid] = Some(tid);
            prev_step_set.push(gid);
            if !was {
                gt_frag_count[gid] += 1;
            }
            res.motp_sum += f.sim(i, j);
        }
        let m = pairs.len() as u64;
        res.tp += m;
        res.fn_ += g as u64 - m;
        res.fp += k as u64 - m;
    }
    for (&count, &matched) in gt_id_count.iter().zip(&gt_matched_count) {
        if count == 0 {
            continue;
        }
        let ratio = f64::from(matched) / f64::from(count);
        if ratio > 0.8 {
            res.mt += 1;
        } else if ratio >= 0.2 {
            res.pt += 1;
        }
    }
    res.ml = n as u64 - res.mt - res.pt;
    res.frag = gt_frag_count
        .iter()
        .filter(|&&c| c > 0)
        .map(|&c| u64::from(c) - 1)
        .sum();
    res
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::input::{Benchmark, BoxRow, SequenceInput};
    use crate::prepare::prepare;

    fn counts(gt: Vec<BoxRow>, res: Vec<BoxRow>, frames: u32) -> ClearCounts {
        let input = SequenceInput::new("s", frames, gt, res).unwrap();
        eval_clear(&prepare(&input, Benchmark::Mot15).unwrap())
    }

    const A: [f64; 4] = [0.0, 0.0, 10.0, 20.0];
    const B: [f64; 4] = [100.0, 0.0, 10.0, 20.0];

    #[test]
    fn a_frame_without_tracker_boxes_does_not_break_continuity() {
        // Object 1 on frames 1..=3, tracked as 7 on frames 1 and 3 only; frame 2 has no tracker box at
        // all, so TrackEval skips it without resetting the previous matches: no fragmentation.
        let gt = (1..=3).map(|f| BoxRow::new(f, 1, A)).collect();
        let res = vec![BoxRow::new(1, 7, A), BoxRow::new(3, 7, A)];
        let c = counts(gt, res, 3);
        assert_eq!((c.tp, c.fn_, c.frag, c.idsw), (2, 1, 0, 0));
        // With another tracker box on frame 2 (elsewhere), the gap counts as a fragmentation.
        let gt = (1..=3).map(|f| BoxRow::new(f, 1, A)).collect();
        let res = vec![
            BoxRow::new(1, 7, A),
            BoxRow::new(2, 8, B),
            BoxRow::new(3, 7, A),
        ];
        let c = counts(gt, res, 3);
        assert_eq!((c.tp, c.fn_, c.fp, c.frag, c.idsw), (2, 1, 1, 1, 0));
    }

    #[test]
    fn switches_count_against_the_last_match_however_old() {
        // Tracked as 7, lost for a frame (tracker 8 elsewhere), then tracked as 9: one switch.
        let gt = (1..=3).map(|f| BoxRow::new(f, 1, A)).collect();
        let res = vec![
            BoxRow::new(1, 7, A),
            BoxRow::new(2, 8, B),
            BoxRow::new(3, 9, A),
        ];
        let c = counts(gt, res, 3);
        assert_eq!((c.idsw, c.frag), (1, 1));
    }

    #[test]
    fn keeps_the_previous_pair_over_a_better_overlap() {
        // Frame 2: tracker 7 still overlaps gt 1 (IoU 0.6) while tracker 8 fits it perfectly; the
        // previous pair wins and no switch is counted.
        let gt = vec![BoxRow::new(1, 1, A), BoxRow::new(2, 1, A)];
        let res = vec![
            BoxRow::new(1, 7, A),
            BoxRow::new(2, 7, [0.0, 0.0, 6.0, 20.0]),
            BoxRow::new(2, 8, A),
        ];
        let c = counts(gt, res, 2);
        assert_eq!((c.tp, c.fp, c.idsw), (2, 1, 0));
        assert!((c.motp() - 0.8).abs() < 1e-12, "{}", c.motp());
    }
}
