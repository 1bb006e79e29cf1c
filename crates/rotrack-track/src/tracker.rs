//! The ByteTrack / BoT-SORT track lifecycle.
//!
//! A frame is processed in three calls, so that the pipeline can put motion compensation and
//! association between them:
//! 1. [`Tracker::predict`]: Kalman prediction of the tracked (confirmed) and lost tracks;
//! 2. [`Tracker::apply_warp`]: the camera/robot motion warp applied to those and the unconfirmed tracks;
//! 3. [`Tracker::views`] for the associator, then [`Tracker::update`] with its [`Assignment`]:
//!    matched tracks are updated or re-activated, unmatched confirmed tracks become lost, unmatched
//!    unconfirmed tracks are removed, new tracks start from unmatched high-score detections, lost tracks
//!    older than the buffer are removed, and duplicates between tracked and lost tracks are resolved.
//!
//! The list handling mirrors the reference code line by line (`joint_stracks`, `sub_stracks`,
//! `remove_duplicate_stracks`), including where it is odd; see [`RemovalPolicy`].

use std::collections::HashSet;

use rotrack_core::{
    Assignment, BBox, Detection, IouConvention, TrackOutput, TrackState, TrackView, Warp,
};
use serde::{Deserialize, Serialize};

use crate::kalman::{Covariance, KalmanFilter, KalmanModel, State};

/// Which tracks are reported on each frame.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum OutputPolicy {
    /// Only confirmed tracks (ByteTrack's `is_activated`). The default.
    #[default]
    Confirmed,
    /// Every track in the tracked state, confirmed or not (what BoT-SORT's `update` returns).
    Tracked,
}

/// When a removed lost track leaves the lost list.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum RemovalPolicy {
    /// On the frame it is removed. The sound default.
    #[default]
    Immediate,
    /// As the reference code does: the lost list is filtered by the removed tracks of *earlier*
    /// frames, so a track removed for age stays in the lost list (and can be matched in the first
    /// stage) for one more frame; and a re-found track that was once removed is dropped as soon as it
    /// is lost again. Needed to reproduce the reference outputs.
    Reference,
}

/// The stated range of every numeric option of [`TrackerConfig`] (checked when a config is
/// read). Score thresholds are in [0, 1], the range of a detector's confidence; the scores of a
/// detections file are read as they are (some files' exceed 1), and a threshold of 1 keeps only
/// those.
pub const TRACKER_RANGES: &[rotrack_core::options::Rule] = &[
    rotrack_core::options::Rule::real(
        "new_track_thresh",
        rotrack_core::options::Interval::closed(0.0, 1.0),
    ),
    rotrack_core::options::Rule::int("track_buffer", 0, 1_000_000),
    rotrack_core::options::Rule::real(
        "duplicate_thresh",
        rotrack_core::options::Interval::closed(0.0, 1.0),
    ),
    rotrack_core::options::Rule::real(
        "min_box_area",
        rotrack_core::options::Interval::closed(0.0, 1e12),
    ),
    rotrack_core::options::Rule::real(
        "max_aspect_ratio",
        rotrack_core::options::Interval::open_closed(0.0, 1e6),
    ),
];

/// Tracker options (the `[tracker]` table).
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct TrackerConfig {
    /// Box parametrisation of the Kalman filter: `xywh` (BoT-SORT) or `xyah` (ByteTrack).
    pub kalman: KalmanModel,
    /// Minimum score of an unmatched detection to start a new track.
    pub new_track_thresh: f64,
    /// Frames a lost track is kept, at 30 fps (scaled by `frame_rate / 30`).
    pub track_buffer: u32,
    /// Which tracks are reported.
    pub output: OutputPolicy,
    /// IoU convention for the duplicate check between tracked and lost tracks.
    pub iou: IouConvention,
    /// IoU distance below which a tracked and a lost track are duplicates.
    pub duplicate_thresh: f64,
    /// When removed tracks leave the lost list.
    pub removal: RemovalPolicy,
    /// Report only tracks whose box area `w · h` (pixels²) is above this: the output filter of
    /// BoT-SORT's and ByteTrack's MOTChallenge evaluation (`tools/track.py`, `min_box_area`: 10
    /// in BoT-SORT, 100 in ByteTrack). Absent: no area filter (the default). The filter only
    /// chooses what is reported; the tracks themselves go on as before.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub min_box_area: Option<f64>,
    /// Report only tracks whose box width / height is at most this (1.6 in both originals'
    /// evaluation: wider boxes are not standing people). Absent: no aspect filter (the default).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub max_aspect_ratio: Option<f64>,
}

impl TrackerConfig {
    /// Whether a box passes the output filter (`min_box_area`, `max_aspect_ratio`), with the
    /// originals' comparisons: kept when `w · h > min_box_area` and not `w / h > max_aspect_ratio`.
    pub fn reports(&self, b: &BBox) -> bool {
        let (w, h) = (b.width(), b.height());
        let area_ok = self.min_box_area.is_none_or(|a| w * h > a);
        let wide = self.max_aspect_ratio.is_some_and(|r| w / h > r);
        area_ok && !wide
    }
}

impl Default for TrackerConfig {
    fn default() -> Self {
        TrackerConfig {
            kalman: KalmanModel::Xywh,
            new_track_thresh: 0.7,
            track_buffer: 30,
            output: OutputPolicy::Confirmed,
            iou: IouConvention::Continuous,
            duplicate_thresh: 0.15,
            removal: RemovalPolicy::Immediate,
            min_box_area: None,
            max_aspect_ratio: None,
        }
    }
}

/// One track.
#[derive(Debug, Clone)]
pub struct Track {
    /// Unique id, from 1.
    pub id: u64,
    /// Kalman mean.
    pub mean: State,
    /// Kalman covariance.
    pub cov: Covariance,
    /// Lifecycle state.
    pub state: TrackState,
    /// Confirmed (`is_activated`).
    pub confirmed: bool,
    /// Score of the last matched detection.
    pub score: f64,
    /// Class of the last matched detection.
    pub class_id: u32,
    /// Index of the last matched detection in its frame's detection list.
    pub det_index: u32,
    /// Last frame the track was matched (or started).
    pub frame_id: u32,
    /// Frame the track started.
    pub start_frame: u32,
    /// Number of consecutive updates.
    pub tracklet_len: u32,
}

/// The tracker: Kalman filter, track lists and lifecycle.
#[derive(Debug)]
pub struct Tracker {
    cfg: TrackerConfig,
    kf: KalmanFilter,
    max_time_lost: u32,
    frame_id: u32,
    next_id: u64,
    slots: Vec<Option<Track>>,
    free: Vec<usize>,
    tracked: Vec<usize>,
    lost: Vec<usize>,
    removed_ids: HashSet<u64>,
    // per-frame scratch
    mark: Vec<u32>,
    stamp: u32,
}

impl Tracker {
    /// A tracker for a sequence at `frame_rate` frames per second.
    pub fn new(cfg: TrackerConfig, frame_rate: f64) -> Self {
        let max_time_lost = (frame_rate / 30.0 * cfg.track_buffer as f64) as u32;
        Tracker {
            kf: KalmanFilter::new(cfg.kalman),
            cfg,
            max_time_lost,
            frame_id: 0,
            next_id: 0,
            slots: Vec::new(),
            free: Vec::new(),
            tracked: Vec::new(),
            lost: Vec::new(),
            removed_ids: HashSet::new(),
            mark: Vec::new(),
            stamp: 0,
        }
    }

    /// The configuration.
    pub fn config(&self) -> &TrackerConfig {
        &self.cfg
    }

    /// Frames a lost track is kept.
    pub fn max_time_lost(&self) -> u32 {
        self.max_time_lost
    }

    /// The number of frames processed so far.
    pub fn frame_id(&self) -> u32 {
        self.frame_id
    }

    fn track(&self, slot: usize) -> &Track {
        self.slots[slot].as_ref().expect("live slot")
    }

    fn track_mut(&mut self, slot: usize) -> &mut Track {
        self.slots[slot].as_mut().expect("live slot")
    }

    /// Slots in the order the associator sees them: tracked list, then lost list.
    fn view_slots(&self) -> impl Iterator<Item = usize> + '_ {
        self.tracked.iter().chain(self.lost.iter()).copied()
    }

    /// Starts a frame: Kalman prediction of the confirmed tracked tracks and the lost tracks
    /// (velocities of the size entries are zeroed for tracks not in the tracked state, as the
    /// reference does). Unconfirmed tracks are not predicted (reference behaviour).
    pub fn predict(&mut self) {
        self.frame_id += 1;
        let zero_from = match self.cfg.kalman {
            KalmanModel::Xywh => 6,
            KalmanModel::Xyah => 7,
        };
        let kf = self.kf;
        let pool: Vec<usize> = self
            .tracked
            .iter()
            .copied()
            .filter(|&s| self.track(s).confirmed)
            .chain(self.lost.iter().copied())
            .collect();
        for s in pool {
            let t = self.track_mut(s);
            if t.state != TrackState::Tracked {
                for i in zero_from..8 {
                    t.mean[i] = 0.0;
                }
            }
            kf.predict(&mut t.mean, &mut t.cov);
        }
    }

    /// Applies the frame's motion warp to every tracked (confirmed or not) and lost track. A
    /// homography is applied through its local affine at each track's centre.
    pub fn apply_warp(&mut self, warp: &Warp) {
        if warp.is_identity() {
            return;
        }
        let kf = self.kf;
        let slots: Vec<usize> = self.view_slots().collect();
        for s in slots {
            let t = self.track_mut(s);
            let a = warp.local_affine(t.mean[0], t.mean[1]);
            kf.apply_affine(&mut t.mean, &mut t.cov, &a);
        }
    }

    /// The tracks as the associator sees them: the tracked list (confirmed and unconfirmed), then the
    /// lost list, with their predicted boxes.
    pub fn views(&self) -> Vec<TrackView> {
        self.view_slots()
            .map(|s| {
                let t = self.track(s);
                TrackView {
                    id: t.id,
                    bbox: self.kf.bbox(&t.mean),
                    state: t.state,
                    confirmed: t.confirmed,
                }
            })
            .collect()
    }

    fn new_stamp(&mut self) -> u32 {
        self.stamp = self.stamp.wrapping_add(1);
        if self.stamp == 0 {
            self.mark.iter_mut().for_each(|m| *m = 0);
            self.stamp = 1;
        }
        if self.mark.len() < self.slots.len() {
            self.mark.resize(self.slots.len(), 0);
        }
        self.stamp
    }

    /// Finishes the frame with the associator's result and returns the reported tracks.
    ///
    /// `frame` is the 1-based frame index written into the outputs; `views` must be the slice that
    /// [`Tracker::views`] returned for this frame (the assignment indexes it).
    pub fn update(
        &mut self,
        frame: u32,
        detections: &[Detection],
        assignment: &Assignment,
    ) -> Vec<TrackOutput> {
        let frame_id = self.frame_id;
        let kf = self.kf;
        let order: Vec<usize> = self.view_slots().collect();
        let n_tracked = self.tracked.len();

        let mut activated: Vec<usize> = Vec::new();
        let mut refind: Vec<usize> = Vec::new();
        let mut lost_new: Vec<usize> = Vec::new();
        let mut removed_new: Vec<u64> = Vec::new();

        for m in &assignment.matches {
            let slot = order[m.track];
            let det = &detections[m.detection];
            let z = kf.measure(&det.bbox);
            let t = self.track_mut(slot);
            kf.update(&mut t.mean, &mut t.cov, &z);
            t.score = det.score;
            t.class_id = det.class_id;
            t.det_index = m.detection as u32;
            t.frame_id = frame_id;
            t.confirmed = true;
            if t.state == TrackState::Tracked {
                t.tracklet_len += 1;
                activated.push(slot);
            } else {
                t.tracklet_len = 0;
                t.state = TrackState::Tracked;
                refind.push(slot);
            }
        }
        for &i in &assignment.unmatched_tracks {
            let slot = order[i];
            let in_tracked = i < n_tracked;
            let t = self.track_mut(slot);
            if in_tracked && t.state == TrackState::Tracked {
                if t.confirmed {
                    t.state = TrackState::Lost;
                    lost_new.push(slot);
                } else {
                    t.state = TrackState::Removed;
                    removed_new.push(t.id);
                }
            }
        }
        for &d in &assignment.unmatched_detections {
            let det = &detections[d];
            if det.score < self.cfg.new_track_thresh {
                continue;
            }
            self.next_id += 1;
            let (mean, cov) = kf.initiate(&kf.measure(&det.bbox));
            let track = Track {
                id: self.next_id,
                mean,
                cov,
                state: TrackState::Tracked,
                confirmed: frame_id == 1,
                score: det.score,
                class_id: det.class_id,
                det_index: d as u32,
                frame_id,
                start_frame: frame_id,
                tracklet_len: 0,
            };
            let slot = match self.free.pop() {
                Some(s) => {
                    self.slots[s] = Some(track);
                    s
                }
                None => {
                    self.slots.push(Some(track));
                    self.slots.len() - 1
                }
            };
            activated.push(slot);
        }
        let max_lost = self.max_time_lost;
        for &slot in &self.lost.clone() {
            let t = self.track_mut(slot);
            if frame_id - t.frame_id > max_lost {
                t.state = TrackState::Removed;
                removed_new.push(t.id);
            }
        }

        // Merge, as the reference does.
        let mut tracked: Vec<usize> = self
            .tracked
            .iter()
            .copied()
            .filter(|&s| self.track(s).state == TrackState::Tracked)
            .collect();
        let stamp = self.new_stamp();
        for &s in &tracked {
            self.mark[s] = stamp;
        }
        for &s in activated.iter().chain(refind.iter()) {
            if self.mark[s] != stamp {
                self.mark[s] = stamp;
                tracked.push(s);
            }
        }
        // sub_stracks(lost, tracked): `mark` holds exactly the tracked set now.
        let mut lost: Vec<usize> = self
            .lost
            .iter()
            .copied()
            .filter(|&s| self.mark[s] != stamp)
            .collect();
        lost.extend(lost_new.iter().copied());
        if self.cfg.removal == RemovalPolicy::Immediate {
            self.removed_ids.extend(removed_new.iter().copied());
        }
        lost.retain(|&s| !self.removed_ids.contains(&self.track(s).id));
        if self.cfg.removal == RemovalPolicy::Reference {
            self.removed_ids.extend(removed_new.iter().copied());
        }
        let (tracked, lost) = self.remove_duplicates(tracked, lost);

        // Free slots of tracks that left both lists.
        let stamp = self.new_stamp();
        for &s in tracked.iter().chain(lost.iter()) {
            self.mark[s] = stamp;
        }
        for &s in self
            .tracked
            .iter()
            .chain(self.lost.iter())
            .chain(activated.iter())
        {
            if self.mark[s] != stamp && self.slots[s].is_some() {
                self.slots[s] = None;
                self.free.push(s);
            }
        }
        self.tracked = tracked;
        self.lost = lost;
        if self.cfg.removal == RemovalPolicy::Immediate {
            // Removed ids are only needed for the reference's resurrection rule.
            self.removed_ids.clear();
        }

        self.tracked
            .iter()
            .map(|&s| self.track(s))
            .filter(|t| self.cfg.output == OutputPolicy::Tracked || t.confirmed)
            .map(|t| (t, kf.bbox(&t.mean)))
            .filter(|(_, b)| self.cfg.reports(b))
            .map(|(t, bbox)| TrackOutput {
                frame,
                id: t.id,
                bbox,
                score: t.score,
                class_id: t.class_id,
                det_index: (t.frame_id == frame_id).then_some(t.det_index),
                point: None,
            })
            .collect()
    }

    fn remove_duplicates(&self, tracked: Vec<usize>, lost: Vec<usize>) -> (Vec<usize>, Vec<usize>) {
        if tracked.is_empty() || lost.is_empty() {
            return (tracked, lost);
        }
        let tb: Vec<BBox> = tracked
            .iter()
            .map(|&s| self.kf.bbox(&self.track(s).mean))
            .collect();
        let lb: Vec<BBox> = lost
            .iter()
            .map(|&s| self.kf.bbox(&self.track(s).mean))
            .collect();
        let mut drop_t = vec![false; tracked.len()];
        let mut drop_l = vec![false; lost.len()];
        for (p, a) in tb.iter().enumerate() {
            for (q, b) in lb.iter().enumerate() {
                if 1.0 - a.iou(b, self.cfg.iou) < self.cfg.duplicate_thresh {
                    let tp = self.track(tracked[p]);
                    let tq = self.track(lost[q]);
                    if tp.frame_id - tp.start_frame > tq.frame_id - tq.start_frame {
                        drop_l[q] = true;
                    } else {
                        drop_t[p] = true;
                    }
                }
            }
        }
        let t = tracked
            .into_iter()
            .zip(drop_t)
            .filter(|(_, d)| !d)
            .map(|(s, _)| s)
            .collect();
        let l = lost
            .into_iter()
            .zip(drop_l)
            .filter(|(_, d)| !d)
            .map(|(s, _)| s)
            .collect();
        (t, l)
    }

    /// Every live track (tracked list, then lost list).
    pub fn tracks(&self) -> impl Iterator<Item = &Track> {
        self.view_slots().map(|s| self.track(s))
    }
}

#[cfg(test)]
mod tests {
    //! The life cycle driven through the real tracker with hand-made detections and assignments
    //! (the associator's part is played by the test: which track id takes which detection).

    use super::*;
    use rotrack_core::{AssociationStage, Match};

    const A: (f64, f64) = (100.0, 100.0);
    const B: (f64, f64) = (400.0, 300.0);

    fn det_at(at: (f64, f64), score: f64) -> Detection {
        Detection::new(BBox::from_tlwh(at.0, at.1, 40.0, 80.0), score)
    }

    /// One frame: predict, then the assignment `pairs` (track id, detection index); every other
    /// track is unmatched and every other detection may start a track. Returns the reported ids.
    fn step(tr: &mut Tracker, dets: &[Detection], pairs: &[(u64, usize)]) -> Vec<u64> {
        tr.predict();
        let views = tr.views();
        let mut matches = Vec::new();
        for &(id, d) in pairs {
            let track = views
                .iter()
                .position(|v| v.id == id)
                .unwrap_or_else(|| panic!("track {id} is not offered to the associator"));
            matches.push(Match {
                track,
                detection: d,
                stage: AssociationStage::First,
            });
        }
        let assignment = Assignment {
            unmatched_tracks: (0..views.len())
                .filter(|i| !matches.iter().any(|m| m.track == *i))
                .collect(),
            unmatched_detections: (0..dets.len())
                .filter(|d| !pairs.iter().any(|p| p.1 == *d))
                .collect(),
            matches,
        };
        let frame = tr.frame_id();
        tr.update(frame, dets, &assignment)
            .iter()
            .map(|o| o.id)
            .collect()
    }

    fn state_of(tr: &Tracker, id: u64) -> Option<(TrackState, bool)> {
        tr.tracks()
            .find(|t| t.id == id)
            .map(|t| (t.state, t.confirmed))
    }

    #[test]
    fn the_output_filter_compares_as_the_originals_do() {
        let none = TrackerConfig::default();
        let f = TrackerConfig {
            min_box_area: Some(10.0),
            max_aspect_ratio: Some(1.6),
            ..TrackerConfig::default()
        };
        let b = |w, h| BBox::from_tlwh(5.0, 5.0, w, h);
        // Area strictly above 10; width/height at most 1.6.
        assert!(!f.reports(&b(2.0, 5.0)) && f.reports(&b(2.0, 5.5)));
        assert!(f.reports(&b(16.0, 10.0)) && !f.reports(&b(16.5, 10.0)));
        assert!(none.reports(&b(2.0, 5.0)) && none.reports(&b(16.5, 10.0)));
    }

    #[test]
    fn the_lost_buffer_scales_with_the_frame_rate() {
        let cfg = TrackerConfig::default();
        assert_eq!(Tracker::new(cfg.clone(), 30.0).max_time_lost(), 30);
        assert_eq!(Tracker::new(cfg.clone(), 15.0).max_time_lost(), 15);
        assert_eq!(Tracker::new(cfg.clone(), 60.0).max_time_lost(), 60);
        let cfg = TrackerConfig {
            track_buffer: 20,
            ..cfg
        };
        // 25 / 30 · 20 = 16.7, truncated.
        assert_eq!(Tracker::new(cfg, 25.0).max_time_lost(), 16);
    }

    #[test]
    fn frame_one_tracks_are_confirmed_at_once_later_ones_on_their_second_frame() {
        let mut tr = Tracker::new(TrackerConfig::default(), 30.0);
        // Frame 1: a confident detection starts a confirmed track, reported at once; a weak one
        // (below new_track_thresh) starts nothing.
        assert_eq!(step(&mut tr, &[det_at(A, 0.9), det_at(B, 0.5)], &[]), [1]);
        assert_eq!(state_of(&tr, 1), Some((TrackState::Tracked, true)));
        assert_eq!(tr.tracks().count(), 1);
        // Frame 2: a new detection starts an unconfirmed track, not reported by default...
        let dets = [det_at(A, 0.9), det_at(B, 0.9)];
        assert_eq!(step(&mut tr, &dets, &[(1, 0)]), [1]);
        assert_eq!(state_of(&tr, 2), Some((TrackState::Tracked, false)));
        // ... and confirmed (reported, same id) when matched on the next frame.
        assert_eq!(step(&mut tr, &dets, &[(1, 0), (2, 1)]), [1, 2]);
        assert_eq!(state_of(&tr, 2), Some((TrackState::Tracked, true)));
        let t2 = tr.tracks().find(|t| t.id == 2).unwrap();
        assert_eq!((t2.start_frame, t2.frame_id, t2.tracklet_len), (2, 3, 1));
    }

    #[test]
    fn unconfirmed_tracks_are_reported_only_under_the_tracked_policy_and_removed_when_missed() {
        let cfg = TrackerConfig {
            output: OutputPolicy::Tracked,
            ..TrackerConfig::default()
        };
        let mut tr = Tracker::new(cfg, 30.0);
        assert_eq!(step(&mut tr, &[], &[]), Vec::<u64>::new());
        // Frame 2: unconfirmed, but the Tracked policy reports it.
        assert_eq!(step(&mut tr, &[det_at(A, 0.9)], &[]), [1]);
        assert_eq!(state_of(&tr, 1), Some((TrackState::Tracked, false)));
        // Missed on its second frame: removed outright, not lost.
        assert_eq!(step(&mut tr, &[], &[]), Vec::<u64>::new());
        assert_eq!(state_of(&tr, 1), None);
        assert_eq!(tr.tracks().count(), 0);
    }

    #[test]
    fn a_missed_track_is_lost_until_the_scaled_buffer_runs_out_then_removed() {
        // 15 fps: the 30-frame buffer becomes 15 frames.
        let mut tr = Tracker::new(TrackerConfig::default(), 15.0);
        assert_eq!(step(&mut tr, &[det_at(A, 0.9)], &[]), [1]);
        for frame in 2..=16 {
            assert_eq!(step(&mut tr, &[], &[]), Vec::<u64>::new(), "frame {frame}");
            assert_eq!(
                state_of(&tr, 1),
                Some((TrackState::Lost, true)),
                "frame {frame}"
            );
        }
        // Frame 17: 17 - 1 = 16 frames since the last match > 15: removed.
        step(&mut tr, &[], &[]);
        assert_eq!(state_of(&tr, 1), None);
        assert_eq!(tr.tracks().count(), 0);

        // At 60 fps the same track survives those frames.
        let mut tr = Tracker::new(TrackerConfig::default(), 60.0);
        step(&mut tr, &[det_at(A, 0.9)], &[]);
        for _ in 2..=61 {
            step(&mut tr, &[], &[]);
        }
        assert_eq!(state_of(&tr, 1), Some((TrackState::Lost, true)));
        step(&mut tr, &[], &[]);
        assert_eq!(state_of(&tr, 1), None);
    }

    #[test]
    fn a_lost_track_is_reactivated_with_its_id() {
        let mut tr = Tracker::new(TrackerConfig::default(), 30.0);
        step(&mut tr, &[det_at(A, 0.9)], &[]);
        step(&mut tr, &[det_at(A, 0.9)], &[(1, 0)]);
        for _ in 0..3 {
            assert_eq!(step(&mut tr, &[], &[]), Vec::<u64>::new());
        }
        assert_eq!(state_of(&tr, 1), Some((TrackState::Lost, true)));
        // Frame 6: re-found.
        assert_eq!(step(&mut tr, &[det_at(A, 0.9)], &[(1, 0)]), [1]);
        let t = tr.tracks().find(|t| t.id == 1).unwrap();
        assert_eq!(
            (t.state, t.confirmed, t.frame_id, t.tracklet_len),
            (TrackState::Tracked, true, 6, 0)
        );
        assert_eq!(tr.tracks().count(), 1);
        // Back in the tracked list: matched again, its tracklet grows.
        step(&mut tr, &[det_at(A, 0.9)], &[(1, 0)]);
        assert_eq!(tr.tracks().find(|t| t.id == 1).unwrap().tracklet_len, 1);
    }

    #[test]
    fn of_a_tracked_and_a_lost_duplicate_the_shorter_lived_one_goes() {
        // A new (tracked, unconfirmed) track on top of an older lost one: the new one is dropped.
        let mut tr = Tracker::new(TrackerConfig::default(), 30.0);
        step(&mut tr, &[det_at(A, 0.9)], &[]);
        for _ in 2..=5 {
            step(&mut tr, &[det_at(A, 0.9)], &[(1, 0)]);
        }
        // Frame 6: track 1 is missed and lost; the detection starts track 2 in the same place.
        step(&mut tr, &[det_at(A, 0.9)], &[]);
        assert_eq!(state_of(&tr, 1), Some((TrackState::Lost, true)));
        assert_eq!(state_of(&tr, 2), None, "the younger duplicate was kept");
        assert_eq!(tr.tracks().count(), 1);

        // An older tracked track on top of a younger lost one: the lost one is dropped.
        let mut tr = Tracker::new(TrackerConfig::default(), 30.0);
        let twins = [det_at(B, 0.9), det_at(B, 0.9)];
        assert_eq!(step(&mut tr, &twins, &[]), [1, 2]);
        // Frame 2: 1 is matched (age 1), 2 is missed (lost, age 0) in the same place.
        assert_eq!(step(&mut tr, &twins[..1], &[(1, 0)]), [1]);
        assert_eq!(state_of(&tr, 1), Some((TrackState::Tracked, true)));
        assert_eq!(
            state_of(&tr, 2),
            None,
            "the younger lost duplicate was kept"
        );

        // Far apart, a tracked and a lost track are no duplicates.
        let mut tr = Tracker::new(TrackerConfig::default(), 30.0);
        step(&mut tr, &[det_at(A, 0.9), det_at(B, 0.9)], &[]);
        step(&mut tr, &[det_at(A, 0.9)], &[(1, 0)]);
        assert_eq!(state_of(&tr, 1), Some((TrackState::Tracked, true)));
        assert_eq!(state_of(&tr, 2), Some((TrackState::Lost, true)));
    }
}
