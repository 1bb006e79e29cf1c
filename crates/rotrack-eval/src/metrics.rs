//! All metrics of a sequence, their combination over sequences, and the final scores.

use serde::Serialize;

use crate::clear::{eval_clear, ClearCounts};
use crate::error::Result;
use crate::hota::{eval_hota, HotaCounts};
use crate::identity::{eval_identity, IdentityCounts};
use crate::input::{BenchmarkChoice, SequenceInput};
use crate::prepare::{prepare, PreparedSequence};

/// The name TrackEval gives the combination of all sequences.
pub const COMBINED: &str = "COMBINED";

/// Everything needed to report a sequence and to combine it with others.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SequenceCounts {
    /// CLEAR counts.
    pub clear: ClearCounts,
    /// Identity counts.
    pub identity: IdentityCounts,
    /// HOTA per-alpha accumulators.
    pub hota: HotaCounts,
    /// Gt boxes after preprocessing.
    pub gt_dets: u64,
    /// Tracker boxes after preprocessing.
    pub tracker_dets: u64,
    /// Distinct gt ids after preprocessing (summed over sequences when combined).
    pub gt_ids: u64,
    /// Distinct tracker ids after preprocessing (summed over sequences when combined).
    pub tracker_ids: u64,
}

impl SequenceCounts {
    /// The metrics of one prepared sequence.
    pub fn of(seq: &PreparedSequence) -> SequenceCounts {
        // HOTA is the heaviest: it runs beside CLEAR and Identity.
        let (hota, (clear, identity)) = rayon::join(
            || eval_hota(seq),
            || rayon::join(|| eval_clear(seq), || eval_identity(seq)),
        );
        SequenceCounts {
            clear,
            identity,
            hota,
            gt_dets: seq.num_gt_dets as u64,
            tracker_dets: seq.num_tracker_dets as u64,
            gt_ids: seq.num_gt_ids as u64,
            tracker_ids: seq.num_tracker_ids as u64,
        }
    }

    /// TrackEval's COMBINED: counts summed, ratios recomputed, HOTA association and localisation
    /// scores averaged with the per-alpha TP counts as weights.
    pub fn combine<'a>(all: impl IntoIterator<Item = &'a SequenceCounts>) -> SequenceCounts {
        let all: Vec<&SequenceCounts> = all.into_iter().collect();
        let mut clear = ClearCounts::default();
        let mut identity = IdentityCounts::default();
        let (mut gt_dets, mut tracker_dets, mut gt_ids, mut tracker_ids) = (0, 0, 0, 0);
        for c in &all {
            clear.add(&c.clear);
            identity.add(&c.identity);
            gt_dets += c.gt_dets;
            tracker_dets += c.tracker_dets;
            gt_ids += c.gt_ids;
            tracker_ids += c.tracker_ids;
        }
        let hota = HotaCounts::combine(all.iter().map(|c| &c.hota));
        SequenceCounts {
            clear,
            identity,
            hota,
            gt_dets,
            tracker_dets,
            gt_ids,
            tracker_ids,
        }
    }

    /// The final scores.
    pub fn scores(&self) -> Scores {
        let (c, i, h) = (&self.clear, &self.identity, &self.hota);
        Scores {
            hota: 100.0 * h.hota(),
            det_a: 100.0 * h.det_a(),
            ass_a: 100.0 * h.ass_a(),
            det_re: 100.0 * h.det_re(),
            det_pr: 100.0 * h.det_pr(),
            ass_re: 100.0 * h.ass_re(),
            ass_pr: 100.0 * h.ass_pr(),
            loc_a: 100.0 * h.loc_a(),
            mota: 100.0 * c.mota(),
            motp: 100.0 * c.motp(),
            moda: 100.0 * c.moda(),
            recall: 100.0 * c.recall(),
            precision: 100.0 * c.precision(),
            idf1: 100.0 * i.idf1(),
            idr: 100.0 * i.idr(),
            idp: 100.0 * i.idp(),
            tp: c.tp,
            fp: c.fp,
            fn_: c.fn_,
            idsw: c.idsw,
            frag: c.frag,
            mt: c.mt,
            pt: c.pt,
            ml: c.ml,
            idtp: i.idtp,
            idfn: i.idfn,
            idfp: i.idfp,
            gt_dets: self.gt_dets,
            gt_ids: self.gt_ids,
            tracker_dets: self.tracker_dets,
            tracker_ids: self.tracker_ids,
        }
    }
}

/// Final scores. Ratios are in percent (0..100) as TrackEval prints them; MOTP is the mean IoU of
/// the CLEAR matches in percent (py-motmetrics reports `1 - IoU` as a fraction instead). HOTA-family
/// values are means over the 19 alphas.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Scores {
    /// HOTA.
    #[serde(rename = "HOTA")]
    pub hota: f64,
    /// Detection accuracy.
    #[serde(rename = "DetA")]
    pub det_a: f64,
    /// Association accuracy.
    #[serde(rename = "AssA")]
    pub ass_a: f64,
    /// Detection recall.
    #[serde(rename = "DetRe")]
    pub det_re: f64,
    /// Detection precision.
    #[serde(rename = "DetPr")]
    pub det_pr: f64,
    /// Association recall.
    #[serde(rename = "AssRe")]
    pub ass_re: f64,
    /// Association precision.
    #[serde(rename = "AssPr")]
    pub ass_pr: f64,
    /// Localisation accuracy.
    #[serde(rename = "LocA")]
    pub loc_a: f64,
    /// MOTA.
    #[serde(rename = "MOTA")]
    pub mota: f64,
    /// MOTP (mean IoU of matches).
    #[serde(rename = "MOTP")]
    pub motp: f64,
    /// MODA.
    #[serde(rename = "MODA")]
    pub moda: f64,
    /// CLEAR recall.
    #[serde(rename = "Recall")]
    pub recall: f64,
    /// CLEAR precision.
    #[serde(rename = "Precision")]
    pub precision: f64,
    /// IDF1.
    #[serde(rename = "IDF1")]
    pub idf1: f64,
    /// Identity recall.
    #[serde(rename = "IDR")]
    pub idr: f64,
    /// Identity precision.
    #[serde(rename = "IDP")]
    pub idp: f64,
    /// CLEAR true positives.
    #[serde(rename = "TP")]
    pub tp: u64,
    /// CLEAR false positives.
    #[serde(rename = "FP")]
    pub fp: u64,
    /// CLEAR false negatives.
    #[serde(rename = "FN")]
    pub fn_: u64,
    /// Identity switches.
    #[serde(rename = "IDSW")]
    pub idsw: u64,
    /// Fragmentations.
    #[serde(rename = "Frag")]
    pub frag: u64,
    /// Mostly tracked.
    #[serde(rename = "MT")]
    pub mt: u64,
    /// Partially tracked.
    #[serde(rename = "PT")]
    pub pt: u64,
    /// Mostly lost.
    #[serde(rename = "ML")]
    pub ml: u64,
    /// Identity true positives.
    #[serde(rename = "IDTP")]
    pub idtp: u64,
    /// Identity false negatives.
    #[serde(rename = "IDFN")]
    pub idfn: u64,
    /// Identity false positives.
    #[serde(rename = "IDFP")]
    pub idfp: u64,
    /// Gt boxes evaluated.
    #[serde(rename = "GT_Dets")]
    pub gt_dets: u64,
    /// Gt ids evaluated.
    #[serde(rename = "GT_IDs")]
    pub gt_ids: u64,
    /// Tracker boxes evaluated.
    #[serde(rename = "Dets")]
    pub tracker_dets: u64,
    /// Tracker ids evaluated.
    #[serde(rename = "IDs")]
    pub tracker_ids: u64,
}

/// The evaluation of one sequence (or of the combination, named [`COMBINED`]).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SequenceEval {
    /// Sequence name.
    pub name: String,
    /// The final scores.
    pub scores: Scores,
    /// The counts the scores come from.
    #[serde(skip)]
    pub counts: SequenceCounts,
}

impl SequenceEval {
    /// Wraps counts with their name and scores.
    pub fn new(name: impl Into<String>, counts: SequenceCounts) -> Self {
        SequenceEval {
            name: name.into(),
            scores: counts.scores(),
            counts,
        }
    }

    /// The COMBINED row of several sequences.
    pub fn combined<'a>(all: impl IntoIterator<Item = &'a SequenceEval>) -> SequenceEval {
        SequenceEval::new(
            COMBINED,
            SequenceCounts::combine(all.into_iter().map(|s| &s.counts)),
        )
    }
}

/// Preprocesses and evaluates one sequence.
pub fn evaluate_sequence(
    input: &SequenceInput,
    benchmark: BenchmarkChoice,
) -> Result<SequenceEval> {
    let rules = benchmark.resolve(&input.name, &input.gt);
    let prepared = prepare(input, rules)?;
    Ok(SequenceEval::new(
        input.name.clone(),
        SequenceCounts::of(&prepared),
    ))
}
