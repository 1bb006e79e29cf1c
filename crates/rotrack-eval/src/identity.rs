//! Identity metrics (Ristani et al. 2016, IDF1/IDP/IDR) with TrackEval's conventions
//! (`metrics/identity.py`): a gt and a tracker box can match where IoU >= 0.5; gt and tracker ids are
//! paired once for the whole sequence so as to maximise the number of such co-occurrences (IDTP).
//!
//! TrackEval builds a `(G + T) x (G + T)` cost matrix with dummy rows and columns; its optimum is
//! the maximum-weight bipartite matching of gt ids to tracker ids on the co-occurrence counts, which
//! is what is solved here (ids without any co-occurrence are left out of the matrix).

use std::collections::{BTreeMap, HashMap};

use serde::Serialize;

use crate::matching::Matcher;
use crate::prepare::PreparedSequence;

/// Summable identity counts.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize)]
pub struct IdentityCounts {
    /// Gt boxes matched with the tracker id their gt id is paired with.
    pub idtp: u64,
    /// Gt boxes not so matched.
    pub idfn: u64,
    /// Tracker boxes not so matched.
    pub idfp: u64,
}

impl IdentityCounts {
    /// Adds another sequence's counts.
    pub fn add(&mut self, o: &IdentityCounts) {
        self.idtp += o.idtp;
        self.idfn += o.idfn;
        self.idfp += o.idfp;
    }

    /// IDR = IDTP / max(1, IDTP + IDFN).
    pub fn idr(&self) -> f64 {
        self.idtp as f64 / (self.idtp + self.idfn).max(1) as f64
    }

    /// IDP = IDTP / max(1, IDTP + IDFP).
    pub fn idp(&self) -> f64 {
        self.idtp as f64 / (self.idtp + self.idfp).max(1) as f64
    }

    /// IDF1 = IDTP / max(1, IDTP + IDFN / 2 + IDFP / 2).
    pub fn idf1(&self) -> f64 {
        self.idtp as f64
            / (self.idtp as f64 + 0.5 * self.idfn as f64 + 0.5 * self.idfp as f64).max(1.0)
    }
}

const THRESHOLD: f64 = 0.5;

/// Identity counts of one prepared sequence.
pub fn eval_identity(seq: &PreparedSequence) -> IdentityCounts {
    let gt_total = seq.num_gt_dets as u64;
    let trk_total = seq.num_tracker_dets as u64;
    if trk_total == 0 || gt_total == 0 {
        return IdentityCounts {
            idtp: 0,
            idfn: gt_total,
            idfp: trk_total,
        };
    }
    // Co-occurrence counts of (gt id, tracker id) with IoU >= 0.5 (TrackEval: no epsilon here).
    let mut co: BTreeMap<(u32, u32), u32> = BTreeMap::new();
    for f in &seq.frames {
        for (i, &g) in f.gt_ids.iter().enumerate() {
            for (j, &t) in f.tracker_ids.iter().enumerate() {
                if f.sim(i, j) >= THRESHOLD {
                    *co.entry((g, t)).or_insert(0) += 1;
                }
            }
        }
    }
    // Compact the ids that co-occur at all, then solve one dense matching over them.
    let mut gt_index: HashMap<u32, usize> = HashMap::new();
    let mut trk_index: HashMap<u32, usize> = HashMap::new();
    for &(g, t) in co.keys() {
        let n = gt_index.len();
        gt_index.entry(g).or_insert(n);
        let n = trk_index.len();
        trk_index.entry(t).or_insert(n);
    }
    let (rows, cols) = (gt_index.len(), trk_index.len());
    let mut weight = vec![0.0; rows * cols];
    for (&(g, t), &c) in &co {
        weight[gt_index[&g] * cols + trk_index[&t]] = f64::from(c);
    }
    let mut pairs = Vec::new();
    Matcher::default().max_weight(&weight, rows, cols, 0.0, &mut pairs);
    let idtp: u64 = pairs
        .iter()
        .map(|&(r, c)| weight[r * cols + c] as u64)
        .sum();
    IdentityCounts {
        idtp,
        idfn: gt_total - idtp,
        idfp: trk_total - idtp,
    }
}
