//! Frame sources: what a pipeline pulls frames from.

use std::path::Path;

use rotrack_core::{Frame, Result};

use crate::seqinfo::SeqInfo;

/// A sequence that yields frames in order.
pub trait FrameSource: Send {
    /// The sequence's `seqinfo.ini`.
    fn info(&self) -> &SeqInfo;

    /// The sequence folder.
    fn dir(&self) -> &Path;

    /// The next frame (1-based indices, in order), `None` after the last. `load_color` asks for the
    /// colour image; sources without images return an error naming the missing file when asked.
    fn next_frame(&mut self, load_color: bool) -> Option<Result<Frame>>;

    /// Every IMU sample of the sequence at once (IMU clock), for tools that need the whole stream
    /// (calibration); `None` when the source has no IMU or cannot give it up front.
    fn all_imu(&mut self) -> Result<Option<Vec<rotrack_core::ImuSample>>> {
        Ok(None)
    }

    /// Makes each frame's IMU window reach `seconds` past the frame's time
    /// ([`crate::imu_stream::ImuStream::set_lookahead`]); a source without an IMU ignores it. Called before
    /// the first frame, with what the motion compensator asks for
    /// ([`rotrack_core::MotionCompensator::imu_lookahead_s`]).
    fn set_imu_lookahead(&mut self, seconds: f64) {
        let _ = seconds;
    }

    /// The absolute time of `timestamp` 0 in nanoseconds on the source's clock (a recording's
    /// header stamps: since the epoch), for a source whose frame times are rebased to start at 0;
    /// `None` when the frame times are the source's own (absolute, as EuRoC's and TUM's, or
    /// without an origin, as a folder's or a video's).
    fn time_origin_ns(&self) -> Option<i64> {
        None
    }
}

/// The absolute stamp in nanoseconds of frame time `t` (seconds) of a source whose times start
/// at `origin_ns` ([`FrameSource::time_origin_ns`]): `origin_ns + round(t * 1e9)`, in integers
/// (an epoch in nanoseconds is beyond f64's exact range), saturating; a non-finite `t` is 0 s.
pub fn stamp_ns(origin_ns: i64, t: f64) -> i64 {
    let t = if t.is_finite() { t } else { 0.0 };
    origin_ns.saturating_add((t * 1e9).round() as i64)
}

#[cfg(test)]
mod tests {
    #[test]
    fn stamps_are_exact_at_the_epoch() {
        let origin = 1_700_000_000_123_456_789;
        assert_eq!(super::stamp_ns(origin, 1.5), 1_700_000_001_623_456_789);
        assert_eq!(super::stamp_ns(origin, 0.0), origin);
        assert_eq!(super::stamp_ns(0, -3.0), -3_000_000_000);
        assert_eq!(super::stamp_ns(origin, f64::NAN), origin);
        assert_eq!(super::stamp_ns(i64::MAX - 1, 10.0), i64::MAX);
    }
}
