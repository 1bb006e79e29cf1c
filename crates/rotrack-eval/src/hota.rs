//! HOTA (Luiten et al., IJCV 2021) with TrackEval's conventions (`metrics/hota.py`): 19 localisation
//! thresholds alpha = 0.05, 0.10, ..., 0.95; per frame one matching that maximises
//! `global alignment (gt id, tracker id) x IoU`, whose pairs count as true positives at every alpha
//! their IoU reaches; association scores from the per-alpha match counts of each id pair.
//! Summary values are the means over the 19 alphas.

// The per-alpha arrays are indexed in parallel; index loops read clearer than zipped iterators.
#![allow(clippy::needless_range_loop)]

use std::collections::{BTreeMap, HashMap};

use serde::Serialize;

use crate::matching::Matcher;
use crate::prepare::{PreparedSequence, EPS};
use rayon::prelude::*;

/// The number of alpha thresholds.
pub const NUM_ALPHAS: usize = 19;

/// The alpha thresholds, `0.05 + 0.05 i` as `np.arange(0.05, 0.99, 0.05)` computes them.
pub fn alphas() -> [f64; NUM_ALPHAS] {
    std::array::from_fn(|i| 0.05 + i as f64 * 0.05)
}

/// Per-alpha HOTA accumulators of a sequence; combinable with [`HotaCounts::combine`].
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct HotaCounts {
    /// True positives per alpha.
    pub tp: [f64; NUM_ALPHAS],
    /// False negatives per alpha.
    pub fn_: [f64; NUM_ALPHAS],
    /// False positives per alpha.
    pub fp: [f64; NUM_ALPHAS],
    /// Association accuracy per alpha (a TP-weighted mean).
    pub ass_a: [f64; NUM_ALPHAS],
    /// Association recall per alpha.
    pub ass_re: [f64; NUM_ALPHAS],
    /// Association precision per alpha.
    pub ass_pr: [f64; NUM_ALPHAS],
    /// Localisation accuracy per alpha (mean IoU of the TPs; 1 where there are none, as TrackEval).
    pub loc_a: [f64; NUM_ALPHAS],
}

impl Default for HotaCounts {
    fn default() -> Self {
        let z = [0.0; NUM_ALPHAS];
        HotaCounts {
            tp: z,
            fn_: z,
            fp: z,
            ass_a: z,
            ass_re: z,
            ass_pr: z,
            loc_a: [1.0; NUM_ALPHAS],
        }
    }
}

fn mean(v: &[f64; NUM_ALPHAS]) -> f64 {
    v.iter().sum::<f64>() / NUM_ALPHAS as f64
}

impl HotaCounts {
    /// Combines sequences as TrackEval does: TP/FN/FP summed, AssA/AssRe/AssPr and LocA averaged
    /// with the TP counts as weights.
    pub fn combine<'a>(all: impl IntoIterator<Item = &'a HotaCounts>) -> HotaCounts {
        let mut out = HotaCounts {
            loc_a: [0.0; NUM_ALPHAS],
            ..HotaCounts::default()
        };
        let mut loc_sum = [0.0; NUM_ALPHAS];
        for c in all {
            for a in 0..NUM_ALPHAS {
                out.tp[a] += c.tp[a];
                out.fn_[a] += c.fn_[a];
                out.fp[a] += c.fp[a];
                out.ass_a[a] += c.ass_a[a] * c.tp[a];
                out.ass_re[a] += c.ass_re[a] * c.tp[a];
                out.ass_pr[a] += c.ass_pr[a] * c.tp[a];
                loc_sum[a] += c.loc_a[a] * c.tp[a];
            }
        }
        for a in 0..NUM_ALPHAS {
            let w = out.tp[a].max(1.0);
            out.ass_a[a] /= w;
            out.ass_re[a] /= w;
            out.ass_pr[a] /= w;
            out.loc_a[a] = loc_sum[a].max(1e-10) / out.tp[a].max(1e-10);
        }
        out
    }

    /// DetRe per alpha.
    pub fn det_re_per_alpha(&self) -> [f64; NUM_ALPHAS] {
        std::array::from_fn(|a| self.tp[a] / (self.tp[a] + self.fn_[a]).max(1.0))
    }

    /// DetPr per alpha.
    pub fn det_pr_per_alpha(&self) -> [f64; NUM_ALPHAS] {
        std::array::from_fn(|a| self.tp[a] / (self.tp[a] + self.fp[a]).max(1.0))
    }

    /// DetA per alpha.
    pub fn det_a_per_alpha(&self) -> [f64; NUM_ALPHAS] {
        std::array::from_fn(|a| self.tp[a] / (self.tp[a] + self.fn_[a] + self.fp[a]).max(1.0))
    }

    /// HOTA per alpha: `sqrt(DetA * AssA)`.
    pub fn hota_per_alpha(&self) -> [f64; NUM_ALPHAS] {
        let det_a = self.det_a_per_alpha();
        std::array::from_fn(|a| (det_a[a] * self.ass_a[a]).sqrt())
    }

    /// HOTA averaged over alpha.
    pub fn hota(&self) -> f64 {
        mean(&self.hota_per_alpha())
    }
    /// DetA averaged over alpha.
    pub fn det_a(&self) -> f64 {
        mean(&self.det_a_per_alpha())
    }
    /// AssA averaged over alpha.
    pub fn ass_a(&self) -> f64 {
        mean(&self.ass_a)
    }
    /// DetRe averaged over alpha.
    pub fn det_re(&self) -> f64 {
        mean(&self.det_re_per_alpha())
    }
    /// DetPr averaged over alpha.
    pub fn det_pr(&self) -> f64 {
        mean(&self.det_pr_per_alpha())
    }
    /// AssRe averaged over alpha.
    pub fn ass_re(&self) -> f64 {
        mean(&self.ass_re)
    }
    /// AssPr averaged over alpha.
    pub fn ass_pr(&self) -> f64 {
        mean(&self.ass_pr)
    }
    /// LocA averaged over alpha.
    pub fn loc_a(&self) -> f64 {
        mean(&self.loc_a)
    }
}

#[inline]
fn key(g: u32, t: u32) -> u64 {
    (u64::from(g) << 32) | u64::from(t)
}

/// Id pairs (gt, tracker) up to which the accumulators are dense matrices (as TrackEval's numpy
/// arrays are): 4 Mi pairs, 48 MiB; larger id sets use maps.
const DENSE_PAIRS: usize = 1 << 22;

/// The per-id-pair accumulators of HOTA: the soft co-occurrence (`potential`) and the per-alpha
/// match counts. Dense matrices for the usual id counts, maps beyond [`DENSE_PAIRS`]; both give
/// the same sums in the same order (frame order per pair, pairs in (gt, tracker) order).
enum Pairs {
    Dense {
        cols: usize,
        potential: Vec<f64>,
        /// Index into `counts` of each pair's match counts (`u32::MAX`: none yet).
        slot: Vec<u32>,
        counts: Vec<[u32; NUM_ALPHAS]>,
    },
    Sparse {
        potential: HashMap<u64, f64>,
        counts: BTreeMap<u64, [u32; NUM_ALPHAS]>,
    },
}

impl Pairs {
    fn new(gt_ids: usize, tracker_ids: usize) -> Pairs {
        match gt_ids.checked_mul(tracker_ids) {
            Some(n) if n <= DENSE_PAIRS => Pairs::Dense {
                cols: tracker_ids,
                potential: vec![0.0; n],
                slot: vec![u32::MAX; n],
                counts: Vec::new(),
            },
            _ => Pairs::Sparse {
                potential: HashMap::new(),
                counts: BTreeMap::new(),
            },
        }
    }

    #[inline]
    fn add_potential(&mut self, g: u32, t: u32, v: f64) {
        match self {
            Pairs::Dense {
                cols, potential, ..
            } => potential[g as usize * *cols + t as usize] += v,
            Pairs::Sparse { potential, .. } => *potential.entry(key(g, t)).or_insert(0.0) += v,
        }
    }

    /// The pair's potential, `None` when it never overlapped.
    #[inline]
    fn potential(&self, g: u32, t: u32) -> Option<f64> {
        match self {
            // A pair that overlapped has a positive sum (each term is positive).
            Pairs::Dense {
                cols, potential, ..
            } => Some(potential[g as usize * *cols + t as usize]).filter(|&p| p > 0.0),
            Pairs::Sparse { potential, .. } => potential.get(&key(g, t)).copied(),
        }
    }

    #[inline]
    fn counts(&mut self, g: u32, t: u32) -> &mut [u32; NUM_ALPHAS] {
        match self {
            Pairs::Dense {
                cols, slot, counts, ..
            } => {
                let i = g as usize * *cols + t as usize;
                if slot[i] == u32::MAX {
                    slot[i] = counts.len() as u32;
                    counts.push([0; NUM_ALPHAS]);
                }
                &mut counts[slot[i] as usize]
            }
            Pairs::Sparse { counts, .. } => counts.entry(key(g, t)).or_insert([0; NUM_ALPHAS]),
        }
    }

    /// Every matched pair's counts in (gt, tracker) order.
    fn for_each_match(&self, mut f: impl FnMut(usize, usize, &[u32; NUM_ALPHAS])) {
        match self {
            Pairs::Dense {
                cols, slot, counts, ..
            } => {
                for (i, &s) in slot.iter().enumerate() {
                    if s != u32::MAX {
                        f(i / cols, i % cols, &counts[s as usize]);
                    }
                }
            }
            Pairs::Sparse { counts, .. } => {
                for (&k, c) in counts {
                    f((k >> 32) as usize, (k & 0xffff_ffff) as usize, c);
                }
            }
        }
    }
}

/// HOTA accumulators of one prepared sequence.
pub fn eval_hota(seq: &PreparedSequence) -> HotaCounts {
    let mut res = HotaCounts::default();
    if seq.num_tracker_dets == 0 {
        res.fn_ = [seq.num_gt_dets as f64; NUM_ALPHAS];
        return res;
    }
    if seq.num_gt_dets == 0 {
        res.fp = [seq.num_tracker_dets as f64; NUM_ALPHAS];
        return res;
    }
    let alphas = alphas();
    let mut gt_count = vec![0.0f64; seq.num_gt_ids];
    let mut trk_count = vec![0.0f64; seq.num_tracker_ids];
    // Soft co-occurrence of id pairs: each frame's IoU normalised by the row and column sums.
    let mut pairs_acc = Pairs::new(seq.num_gt_ids, seq.num_tracker_ids);
    let mut row_sum = Vec::new();
    let mut col_sum = Vec::new();
    for f in &seq.frames {
        let (g, k) = (f.gt_ids.len(), f.tracker_ids.len());
        row_sum.clear();
        row_sum.resize(g, 0.0);
        col_sum.clear();
        col_sum.resize(k, 0.0);
        for i in 0..g {
            for j in 0..k {
                let s = f.sim(i, j);
                row_sum[i] += s;
                col_sum[j] += s;
            }
        }
        for i in 0..g {
            for j in 0..k {
                let s = f.sim(i, j);
                let denom = row_sum[i] + col_sum[j] - s;
                if s > 0.0 && denom > EPS {
                    pairs_acc.add_potential(f.gt_ids[i], f.tracker_ids[j], s / denom);
                }
            }
        }
        for &gid in &f.gt_ids {
            gt_count[gid as usize] += 1.0;
        }
        for &tid in &f.tracker_ids {
            trk_count[tid as usize] += 1.0;
        }
    }
    // Per id pair (in `pairs_acc`), the number of frames matched at each alpha; visited in
    // (gt, tracker) order below, so that the sums are taken in one order and a run gives the same
    // bits every time.
    // Each frame's matching on its own (in parallel: it reads only the finished potentials), then
    // the counts in frame order, so the sums are those of one sequential pass.
    let pairs_of: Vec<Vec<(usize, usize)>> = seq
        .frames
        .par_iter()
        .map_init(
            || (Matcher::default(), Vec::new()),
            |(matcher, score), f| {
                let (g, k) = (f.gt_ids.len(), f.tracker_ids.len());
                let mut pairs = Vec::new();
                if g == 0 || k == 0 {
                    return pairs;
                }
                score.clear();
                for (i, &gid) in f.gt_ids.iter().enumerate() {
                    for (j, &tid) in f.tracker_ids.iter().enumerate() {
                        let s = f.sim(i, j);
                        let weighted = if s > 0.0 {
                            let alignment = match pairs_acc.potential(gid, tid) {
                                Some(p) => {
                                    p / (gt_count[gid as usize] + trk_count[tid as usize] - p)
                                }
                                None => 0.0,
                            };
                            alignment * s
                        } else {
                            0.0
                        };
                        score.push(weighted);
                    }
                }
                matcher.max_weight(score, g, k, 0.0, &mut pairs);
                pairs
            },
        )
        .collect();
    let mut loc_sum = [0.0f64; NUM_ALPHAS];
    for (f, pairs) in seq.frames.iter().zip(&pairs_of) {
        let (g, k) = (f.gt_ids.len(), f.tracker_ids.len());
        if g == 0 || k == 0 {
            for a in 0..NUM_ALPHAS {
                res.fp[a] += k as f64;
                res.fn_[a] += g as f64;
            }
            continue;
        }
        let mut num_matches = [0usize; NUM_ALPHAS];
        for &(i, j) in pairs {
            let s = f.sim(i, j);
            let entry = pairs_acc.counts(f.gt_ids[i], f.tracker_ids[j]);
            for a in 0..NUM_ALPHAS {
                if s >= alphas[a] - EPS {
                    num_matches[a] += 1;
                    loc_sum[a] += s;
                    entry[a] += 1;
                }
            }
        }
        for a in 0..NUM_ALPHAS {
            res.tp[a] += num_matches[a] as f64;
            res.fn_[a] += (g - num_matches[a]) as f64;
            res.fp[a] += (k - num_matches[a]) as f64;
        }
    }

    let mut ass_a = [0.0; NUM_ALPHAS];
    let mut ass_re = [0.0; NUM_ALPHAS];
    let mut ass_pr = [0.0; NUM_ALPHAS];
    pairs_acc.for_each_match(|g, t, counts| {
        for a in 0..NUM_ALPHAS {
            let m = f64::from(counts[a]);
            if m == 0.0 {
                continue;
            }
            ass_a[a] += m * m / (gt_count[g] + trk_count[t] - m).max(1.0);
            ass_re[a] += m * m / gt_count[g].max(1.0);
            ass_pr[a] += m * m / trk_count[t].max(1.0);
        }
    });
    for a in 0..NUM_ALPHAS {
        let w = res.tp[a].max(1.0);
        res.ass_a[a] = ass_a[a] / w;
        res.ass_re[a] = ass_re[a] / w;
        res.ass_pr[a] = ass_pr[a] / w;
        res.loc_a[a] = loc_sum[a].max(1e-10) / res.tp[a].max(1e-10);
    }
    res
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn alphas_match_numpy_arange() {
        let a = alphas();
        assert_eq!(a[0], 0.05);
        assert_eq!(a[1], 0.1);
        assert!((a[18] - 0.95).abs() < 1e-15);
    }

    #[test]
    fn empty_sequence_scores_zero_and_loca_one() {
        let seq = PreparedSequence {
            num_gt_dets: 5,
            num_gt_ids: 1,
            ..Default::default()
        };
        let c = eval_hota(&seq);
        assert_eq!(c.hota(), 0.0);
        assert_eq!(c.det_a(), 0.0);
        assert_eq!(c.loc_a(), 1.0);
        assert_eq!(c.fn_[0], 5.0);
    }
}
