//! The per-track state of the tracking point: its mode (the box anchor, or an offset found by
//! segmentation), the target's depth, and the bookkeeping of holds, retries and the last mask.

use rotrack_core::BBox;

use crate::config::LocateConfig;
use crate::mask::KeptMask;
use crate::pixels::anchor_of;

#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) enum Mode {
    Center,
    /// Offset from the box centre: fractions of the box size when scaled, pixels otherwise.
    Offset {
        dx: f64,
        dy: f64,
    },
}

#[derive(Debug, Clone)]
pub(crate) struct PointState {
    pub(crate) mode: Mode,
    /// The target's depth: the tracking point's depth on the last frame it was trusted.
    pub(crate) reference_m: Option<f64>,
    /// The frame on which `reference_m` was last read.
    pub(crate) reference_frame: u32,
    pub(crate) last_seen: u32,
    /// Failed segmentations in a row.
    pub(crate) failures: u32,
    /// No segmentation for this track before this frame...
    pub(crate) retry_at: u32,
    /// The last frame this track was segmented on.
    pub(crate) segmented_at: Option<u32>,
    /// ...unless the reading moves away from the one that failed (the occluder moved).
    pub(crate) failed_reading_m: Option<f64>,
    /// Frames in a row whose reading lay behind the target's depth, and the first such reading.
    pub(crate) behind: u32,
    pub(crate) behind_m: f64,
    /// The mask of the last successful segmentation.
    pub(crate) mask: Option<KeptMask>,
    /// Asynchronous segmentation: the frame of this track's request whose mask has not come back.
    pub(crate) in_flight: Option<u32>,
}

impl PointState {
    pub(crate) fn new(frame: u32) -> Self {
        PointState {
            mode: Mode::Center,
            reference_m: None,
            reference_frame: frame,
            last_seen: frame,
            failures: 0,
            retry_at: 0,
            segmented_at: None,
            failed_reading_m: None,
            behind: 0,
            behind_m: 0.0,
            mask: None,
            in_flight: None,
        }
    }

    /// Keeps the tracking point at pixel `(u, v)` of box `b` as an offset from its anchor.
    pub(crate) fn keep_offset(&mut self, b: &BBox, (u, v): (f64, f64), cfg: &LocateConfig) {
        let (cx, cy) = anchor_of(b, cfg);
        let (w, h) = (b.width().max(1.0), b.height().max(1.0));
        self.mode = if cfg.scale_offset {
            Mode::Offset {
                dx: (u - cx) / w,
                dy: (v - cy) / h,
            }
        } else {
            Mode::Offset {
                dx: u - cx,
                dy: v - cy,
            }
        };
    }

    /// Trusts `z` as the target's depth on `frame`.
    pub(crate) fn confirm(&mut self, frame: u32, z: f64) {
        self.reference_m = Some(z);
        self.reference_frame = frame;
        self.failures = 0;
        self.failed_reading_m = None;
        self.behind = 0;
    }
}
