//! # rotrack-assoc-byte
//!
//! ByteTrack's two-stage IoU association (Zhang et al., ByteTrack, ECCV 2022), with the options that
//! make it BoT-SORT's association without ReID (Aharon et al., 2022). Registered as associator kind
//! `byte`.
//!
//! Stages, on the tracks in lifecycle order (tracked, then lost):
//! 1. confirmed tracked + lost tracks against detections with `score > high_thresh`, cost
//!    `1 - IoU` (times the detection score when `fuse_score`), matched below `match_thresh`;
//! 2. the still unmatched *tracked* tracks against detections with `low_thresh < score < high_thresh`,
//!    cost `1 - IoU`, below `second_match_thresh`;
//! 3. unconfirmed tracks against the high-score detections left from stage 1 (fused like stage 1),
//!    below `unconfirmed_match_thresh`.
//!
//! The high-score detections left after stage 3 are the candidates for new tracks. Each stage is an
//! optimal assignment with a cost limit, as `lap.lapjv(extend_cost=True, cost_limit=...)`.
//!
//! Config keys (defaults): `high_thresh = 0.6`, `low_thresh = 0.1`, `match_thresh = 0.8`,
//! `second_match_thresh = 0.5`, `unconfirmed_match_thresh = 0.7`, `fuse_score = true`,
//! `iou = "continuous"` (`"plus-one"` for the reference trackers' `+1` pixel areas).

use rotrack_core::registry::BuildContext;
use rotrack_core::{
    Assignment, AssociationStage, Associator, BBox, Detection, IouConvention, Match, Result,
    TrackState, TrackView,
};
use rotrack_track::assignment::{match_with_limit, MatchScratch};
use rotrack_track::cost::{fuse_score, iou_cost_into};
use serde::{Deserialize, Serialize};

/// Config of the `byte` associator.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ByteConfig {
    /// Detections above this score take part in the first stage and may start tracks.
    pub high_thresh: f64,
    /// Detections at or below this score are ignored.
    pub low_thresh: f64,
    /// Cost limit of the first stage.
    pub match_thresh: f64,
    /// Cost limit of the second (low-score) stage.
    pub second_match_thresh: f64,
    /// Cost limit of the unconfirmed-track stage.
    pub unconfirmed_match_thresh: f64,
    /// Multiply IoU by the detection score in the first and unconfirmed stages (off for MOT20).
    pub fuse_score: bool,
    /// Box area convention for IoU.
    pub iou: IouConvention,
}

impl Default for ByteConfig {
    fn default() -> Self {
        ByteConfig {
            high_thresh: 0.6,
            low_thresh: 0.1,
            match_thresh: 0.8,
            second_match_thresh: 0.5,
            unconfirmed_match_thresh: 0.7,
            fuse_score: true,
            iou: IouConvention::Continuous,
        }
    }
}

/// The two-stage ByteTrack associator.
#[derive(Debug, Default)]
pub struct ByteAssociator {
    cfg: ByteConfig,
    cost: Vec<f64>,
    scratch: MatchScratch,
}

impl ByteAssociator {
    /// An associator with the given options.
    pub fn new(cfg: ByteConfig) -> Self {
        ByteAssociator {
            cfg,
            cost: Vec::new(),
            scratch: MatchScratch::default(),
        }
    }

    /// One stage: matches `rows` (track indices) with `cols` (detection indices).
    fn stage(
        &mut self,
        tracks: &[TrackView],
        dets: &[Detection],
        rows: &[usize],
        cols: &[usize],
        limit: f64,
        fuse: bool,
    ) -> rotrack_track::assignment::LimitedMatching {
        let tb: Vec<BBox> = rows.iter().map(|&i| tracks[i].bbox).collect();
        let db: Vec<BBox> = cols.iter().map(|&j| dets[j].bbox).collect();
        iou_cost_into(&tb, &db, self.cfg.iou, &mut self.cost);
        if fuse {
            let dr: Vec<&Detection> = cols.iter().map(|&j| &dets[j]).collect();
            fuse_score(&mut self.cost, cols.len(), &dr);
        }
        match_with_limit(&self.cost, rows.len(), cols.len(), limit, &mut self.scratch)
    }
}

impl Associator for ByteAssociator {
    fn associate(&mut self, tracks: &[TrackView], dets: &[Detection]) -> Assignment {
        let c = self.cfg.clone();
        let high: Vec<usize> = (0..dets.len())
            .filter(|&j| dets[j].score > c.high_thresh)
            .collect();
        let low: Vec<usize> = (0..dets.len())
            .filter(|&j| dets[j].score > c.low_thresh && dets[j].score < c.high_thresh)
            .collect();
        let unconfirmed: Vec<usize> = (0..tracks.len())
            .filter(|&i| tracks[i].state == TrackState::Tracked && !tracks[i].confirmed)
            .collect();
        let pool: Vec<usize> = (0..tracks.len())
            .filter(|&i| tracks[i].state != TrackState::Tracked || tracks[i].confirmed)
            .collect();

        let mut out = Assignment::default();
        let mut matched = vec![false; tracks.len()];

        let s1 = self.stage(tracks, dets, &pool, &high, c.match_thresh, c.fuse_score);
        for &(r, k) in &s1.matches {
            out.matches.push(Match {
                track: pool[r],
                detection: high[k],
                stage: AssociationStage::First,
            });
            matched[pool[r]] = true;
        }
        let remaining_tracked: Vec<usize> = s1
            .unmatched_rows
            .iter()
            .map(|&r| pool[r])
            .filter(|&i| tracks[i].state == TrackState::Tracked)
            .collect();
        let s2 = self.stage(
            tracks,
            dets,
            &remaining_tracked,
            &low,
            c.second_match_thresh,
            false,
        );
        for &(r, k) in &s2.matches {
            out.matches.push(Match {
                track: remaining_tracked[r],
                detection: low[k],
                stage: AssociationStage::Second,
            });
            matched[remaining_tracked[r]] = true;
        }
        let remaining_high: Vec<usize> = s1.unmatched_cols.iter().map(|&k| high[k]).collect();
        let s3 = self.stage(
            tracks,
            dets,
            &unconfirmed,
            &remaining_high,
            c.unconfirmed_match_thresh,
            c.fuse_score,
        );
        for &(r, k) in &s3.matches {
            out.matches.push(Match {
                track: unconfirmed[r],
                detection: remaining_high[k],
                stage: AssociationStage::Unconfirmed,
            });
            matched[unconfirmed[r]] = true;
        }
        out.unmatched_tracks = (0..tracks.len()).filter(|&i| !matched[i]).collect();
        out.unmatched_detections = s3
            .unmatched_cols
            .iter()
            .map(|&k| remaining_high[k])
            .collect();
        out
    }
}

fn build_byte(cfg: ByteConfig, ctx: &BuildContext) -> Result<Box<dyn Associator>> {
    let bad = |field: &str, msg: &str| rotrack_core::Error::Config {
        role: "associator".into(),
        kind: "byte".into(),
        source_name: ctx.source.clone(),
        message: format!("`{field}` {msg}"),
    };
    for (name, v) in [
        ("high_thresh", cfg.high_thresh),
        ("low_thresh", cfg.low_thresh),
        ("match_thresh", cfg.match_thresh),
        ("second_match_thresh", cfg.second_match_thresh),
        ("unconfirmed_match_thresh", cfg.unconfirmed_match_thresh),
    ] {
        if !(v.is_finite() && (0.0..=1.0).contains(&v)) {
            return Err(bad(name, "must be between 0 and 1"));
        }
    }
    if cfg.low_thresh > cfg.high_thresh {
        return Err(bad("low_thresh", "must not exceed `high_thresh`"));
    }
    Ok(Box::new(ByteAssociator::new(cfg)))
}

/// The stated range of every numeric option of [`ByteConfig`] (checked by `rotrack check` and
/// before every build; printed by `rotrack list`).
pub const BYTE_RANGES: &[rotrack_core::options::Rule] = &[
    rotrack_core::options::Rule::real(
        "high_thresh",
        rotrack_core::options::Interval::closed(0.0, 1.0),
    ),
    rotrack_core::options::Rule::real(
        "low_thresh",
        rotrack_core::options::Interval::closed(0.0, 1.0),
    ),
    rotrack_core::options::Rule::real(
        "match_thresh",
        rotrack_core::options::Interval::closed(0.0, 1.0),
    ),
    rotrack_core::options::Rule::real(
        "second_match_thresh",
        rotrack_core::options::Interval::closed(0.0, 1.0),
    ),
    rotrack_core::options::Rule::real(
        "unconfirmed_match_thresh",
        rotrack_core::options::Interval::closed(0.0, 1.0),
    ),
];

rotrack_core::register_component! {
    role: dyn Associator,
    kind: "byte",
    summary: "ByteTrack two-stage IoU association (BoT-SORT without ReID through its options)",
    config: ByteConfig,
    ranges: BYTE_RANGES,
    build: build_byte,
}

/// Referenced by the `rotrack` facade so that the linker keeps this crate's registrations.
pub fn link() {}

#[cfg(test)]
mod tests {
    use super::*;

    fn view(id: u64, b: BBox, state: TrackState, confirmed: bool) -> TrackView {
        TrackView {
            id,
            bbox: b,
            state,
            confirmed,
        }
    }

    #[test]
    fn low_score_detections_only_match_tracked_tracks_in_stage_two() {
        let b = BBox::new(0.0, 0.0, 10.0, 10.0);
        let tracks = [
            view(1, b, TrackState::Tracked, true),
            view(2, b, TrackState::Lost, true),
        ];
        let dets = [Detection::new(b, 0.3)];
        let mut a = ByteAssociator::new(ByteConfig::default());
        let out = a.associate(&tracks, &dets);
        assert_eq!(
            out.matches,
            vec![Match {
                track: 0,
                detection: 0,
                stage: AssociationStage::Second
            }]
        );
        assert_eq!(out.unmatched_tracks, vec![1]);
        assert!(
            out.unmatched_detections.is_empty(),
            "low detections never start tracks"
        );
    }

    #[test]
    fn unconfirmed_tracks_get_leftover_high_detections() {
        let b = BBox::new(0.0, 0.0, 10.0, 10.0);
        let far = BBox::new(100.0, 100.0, 110.0, 110.0);
        let tracks = [
            view(1, b, TrackState::Tracked, true),
            view(2, far, TrackState::Tracked, false),
        ];
        let dets = [
            Detection::new(far, 0.9),
            Detection::new(b, 0.95),
            Detection::new(BBox::new(300.0, 0.0, 310.0, 10.0), 0.9),
        ];
        let mut a = ByteAssociator::new(ByteConfig::default());
        let out = a.associate(&tracks, &dets);
        assert_eq!(out.matches.len(), 2);
        assert_eq!(
            out.matches[0],
            Match {
                track: 0,
                detection: 1,
                stage: AssociationStage::First
            }
        );
        assert_eq!(
            out.matches[1],
            Match {
                track: 1,
                detection: 0,
                stage: AssociationStage::Unconfirmed
            }
        );
        assert_eq!(out.unmatched_detections, vec![2]);
    }
}
