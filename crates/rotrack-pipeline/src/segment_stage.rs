//! Stage 11, segmentation, behind one interface ([`SegmentStage`]): the segmenter run inside the
//! step ([`InStep`], `[segmenter] run = "sync"`, the default) or on its worker thread
//! ([`crate::segment_worker::SegmentWorker`], `run = "async"`). What a stage returns
//! ([`Segmented`]) says what the resolve stage (12) applies.

use rotrack_core::{
    Frame, LateMask, Mask, Prompt, Result, SegmentOutcome, SegmentRequest, Segmenter, TrackMask,
    TrackOutput,
};

/// The segmentation stage of a frame, whichever way the segmenter runs.
pub trait SegmentStage: Send {
    /// Segments (or sends off) this frame's `requests` for `tracks`; returns what came back.
    fn segment(
        &mut self,
        frame: &Frame,
        tracks: &[TrackOutput],
        requests: Vec<SegmentRequest>,
    ) -> Result<Segmented>;

    /// Counts of the asynchronous segmentation (`None` when the segmenter runs in the step).
    fn stats(&self) -> Option<SegmentStats> {
        None
    }

    /// Whether results are applied a fixed number of frames after their request.
    fn lag_fixed(&self) -> bool {
        false
    }
}

/// What the segmentation stage of a frame produced, for the resolve stage.
#[derive(Debug)]
pub enum Segmented {
    /// Nothing was segmented (no segmenter, or no request for one in the step).
    Nothing,
    /// This frame's masks, one per request, from the segmenter run in the step.
    Now {
        /// The requests, in the order of `masks`.
        requests: Vec<SegmentRequest>,
        /// The segmenter's masks.
        masks: Vec<Mask>,
    },
    /// From the worker: the results of earlier frames' requests that are due on this frame, and
    /// this frame's requests that were sent (their tracks wait for the masks).
    Later {
        /// Earlier frames' results (masks, failures, dropped requests).
        late: Vec<LateMask>,
        /// This frame's requests sent to the worker.
        sent: Vec<SegmentRequest>,
    },
}

impl Segmented {
    /// The masks that came back, cropped to their pixels: this frame's (named by `frame` and the
    /// track of each request among `tracks`), or earlier frames' (each naming its frame).
    pub fn cropped(&self, frame: u32, tracks: &[TrackOutput]) -> Vec<TrackMask> {
        match self {
            Segmented::Nothing => Vec::new(),
            Segmented::Now { requests, masks } => requests
                .iter()
                .zip(masks)
                .filter_map(|(r, m)| {
                    TrackMask::crop(frame, tracks.get(r.track)?.id, m)
                        .map(|c| c.with_background(&r.prompt.background))
                })
                .collect(),
            Segmented::Later { late, .. } => late
                .iter()
                .filter_map(|l| match &l.outcome {
                    SegmentOutcome::Mask(m) => TrackMask::crop(l.frame, l.track_id, m)
                        .map(|c| c.with_background(&l.background)),
                    _ => None,
                })
                .collect(),
        }
    }
}

/// The segmenter inside the step: one call for every request of the frame (one image
/// embedding), none when there is no request.
pub struct InStep(pub Box<dyn Segmenter>);

impl std::fmt::Debug for InStep {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("InStep")
    }
}

impl SegmentStage for InStep {
    fn segment(
        &mut self,
        frame: &Frame,
        _tracks: &[TrackOutput],
        requests: Vec<SegmentRequest>,
    ) -> Result<Segmented> {
        if requests.is_empty() {
            return Ok(Segmented::Nothing);
        }
        let prompts: Vec<Prompt> = requests.iter().map(|r| r.prompt.clone()).collect();
        let masks = self.0.segment(frame, &prompts)?;
        Ok(Segmented::Now { requests, masks })
    }
}

/// Counts of the asynchronous segmentation so far.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct SegmentStats {
    /// Tracks sent to the worker.
    pub requested: u64,
    /// Masks that came back and were applied.
    pub completed: u64,
    /// Requests the segmenter failed on (errors and panics).
    pub failed: u64,
    /// Requests replaced in the queue by a newer one for the same track.
    pub superseded: u64,
    /// Requests dropped from a full queue.
    pub dropped: u64,
    /// Worker calls to the segmenter (one per job: every prompt of one frame).
    pub calls: u64,
    /// Sum and maximum of the frames from a request to the frame its result was applied on.
    pub lag_frames_sum: u64,
    /// See `lag_frames_sum`.
    pub lag_frames_max: u32,
}

impl SegmentStats {
    /// Mean frames from request to applied result (completed and failed requests).
    pub fn mean_lag_frames(&self) -> f64 {
        let n = self.completed + self.failed;
        if n == 0 {
            0.0
        } else {
            self.lag_frames_sum as f64 / n as f64
        }
    }
}
