//! The IMU stream cut into per-frame windows: samples are pushed as they arrive (any rate, out of
//! band of the frames), each frame takes the samples of the interval since the previous frame.
//! The folder reader feeds it from `imu.csv`; a robot program feeds it from its driver.

use std::collections::VecDeque;

use rotrack_core::{Error, ImuSample, Result};

/// The most samples kept while no frame takes them (at 1 kHz, about a minute); older ones are
/// dropped and counted.
pub const MAX_BUFFERED: usize = 65_536;

/// IMU samples waiting for the frames that span them.
///
/// [`push`](Self::push) checks each sample (finite values, strictly increasing time);
/// [`window`](Self::window) returns the samples of `[previous frame time, frame time]` with one
/// bracketing sample on each side when there is one: the last sample at or before the previous
/// frame's time and the first at or after this frame's. A sample exactly at a frame time belongs
/// to both neighbouring windows.
///
/// With a look-ahead `L` ([`set_lookahead`](Self::set_lookahead), asked for by a motion
/// compensator that may shift its integration interval, [`rotrack_core::MotionCompensator::imu_lookahead_s`]),
/// every window ends at `tau + L` instead: the windows stay contiguous, each only moved later by
/// `L`, so that a consumer holding a history of samples has those up to `L` past each frame.
#[derive(Debug, Clone, Default)]
pub struct ImuStream {
    /// Samples not yet fully consumed, increasing in time.
    buf: VecDeque<ImuSample>,
    prev_tau: Option<f64>,
    lookahead: f64,
    last_t: Option<f64>,
    dropped: u64,
}

impl ImuStream {
    /// An empty stream.
    pub fn new() -> Self {
        Self::default()
    }

    /// Adds one sample. An error names the field that is not finite, or the previous time when
    /// the sample does not come after it; the stream is unchanged then.
    pub fn push(&mut self, s: ImuSample) -> Result<()> {
        let fields = [
            ("t", s.t),
            ("gx", s.gyro[0]),
            ("gy", s.gyro[1]),
            ("gz", s.gyro[2]),
            ("ax", s.accel[0]),
            ("ay", s.accel[1]),
            ("az", s.accel[2]),
        ];
        if let Some((name, v)) = fields.iter().find(|(_, v)| !v.is_finite()) {
            return Err(Error::component(
                "imu",
                format!("IMU sample at t = {}: `{name}` is {v}, not finite", s.t),
            ));
        }
        if let Some(prev) = self.last_t.filter(|&p| s.t <= p) {
            let what = if s.t == prev {
                "duplicate"
            } else {
                "decreasing"
            };
            return Err(Error::component(
                "imu",
                format!(
                    "{what} IMU timestamp {} (previous sample at {prev}); times must increase strictly",
                    s.t
                ),
            ));
        }
        self.last_t = Some(s.t);
        if self.buf.len() >= MAX_BUFFERED {
            self.buf.pop_front();
            self.dropped += 1;
        }
        self.buf.push_back(s);
        Ok(())
    }

    /// Makes every window reach `seconds` past its frame's time (0 by default; a negative or
    /// non-finite value counts as 0). Set it before the first window.
    pub fn set_lookahead(&mut self, seconds: f64) {
        self.lookahead = if seconds.is_finite() {
            seconds.max(0.0)
        } else {
            0.0
        };
    }

    /// The look-ahead in use, seconds.
    pub fn lookahead(&self) -> f64 {
        self.lookahead
    }

    /// The time of the newest sample.
    pub fn last_time(&self) -> Option<f64> {
        self.last_t
    }

    /// Whether a window ending at `tau` would still take more samples (none at or after `tau` yet).
    pub fn wants_more(&self, tau: f64) -> bool {
        let tau = tau + self.lookahead;
        self.buf.back().is_none_or(|s| s.t < tau)
    }

    /// Samples dropped because no frame took them in time (see [`MAX_BUFFERED`]).
    pub fn dropped(&self) -> u64 {
        self.dropped
    }

    /// The samples of `[previous τ, tau]` with their brackets (IMU clock: a frame's camera time
    /// plus the clock offset; both ends moved by the look-ahead); the stream moves on to `tau`.
    pub fn window(&mut self, tau: f64) -> Vec<ImuSample> {
        let tau = tau + self.lookahead;
        let start = match self.prev_tau {
            // The last sample at or before the previous frame's time; the first sample when none is.
            Some(p) => self.buf.iter().rposition(|s| s.t <= p).unwrap_or(0),
            None => 0,
        };
        let end = self
            .buf
            .iter()
            .position(|s| s.t >= tau)
            .map_or(self.buf.len(), |i| i + 1);
        let out: Vec<ImuSample> = self.buf.range(start..end.max(start)).copied().collect();
        // Keep the last sample at or before `tau`: the next frame's lower bracket.
        if let Some(keep) = self.buf.iter().rposition(|s| s.t <= tau) {
            self.buf.drain(..keep);
        }
        self.prev_tau = Some(tau);
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn s(t: f64) -> ImuSample {
        ImuSample {
            t,
            gyro: [0.1, 0.0, 0.0],
            accel: [0.0, 9.8, 0.0],
        }
    }

    fn times(w: &[ImuSample]) -> Vec<i32> {
        w.iter().map(|s| (s.t * 100.0).round() as i32).collect()
    }

    #[test]
    fn windows_bracket_each_interval_and_share_samples_on_frame_times() {
        let mut st = ImuStream::new();
        for i in 0..=6 {
            st.push(s(0.05 * i as f64)).unwrap();
        }
        assert_eq!(times(&st.window(0.0)), vec![0]);
        assert_eq!(times(&st.window(0.1)), vec![0, 5, 10]);
        assert_eq!(times(&st.window(0.2)), vec![10, 15, 20]);
        // Live: the upper bracket has not arrived yet; the window is what there is.
        assert!(st.wants_more(0.4));
        assert_eq!(times(&st.window(0.4)), vec![20, 25, 30]);
    }

    #[test]
    fn a_lookahead_moves_every_window_later_and_keeps_them_contiguous() {
        let mut st = ImuStream::new();
        st.set_lookahead(0.05);
        for i in 0..=8 {
            st.push(s(0.05 * i as f64)).unwrap();
        }
        assert!(!st.wants_more(0.1));
        assert!(st.wants_more(0.4));
        assert_eq!(times(&st.window(0.0)), vec![0, 5]);
        assert_eq!(times(&st.window(0.1)), vec![5, 10, 15]);
        assert_eq!(times(&st.window(0.2)), vec![15, 20, 25]);
        st.set_lookahead(f64::NAN);
        assert_eq!(st.lookahead(), 0.0);
    }

    #[test]
    fn rejects_non_finite_and_out_of_order_samples_and_stays_usable() {
        let mut st = ImuStream::new();
        st.push(s(1.0)).unwrap();
        let mut bad = s(1.1);
        bad.gyro[1] = f64::NAN;
        let e = st.push(bad).unwrap_err().to_string();
        assert!(e.contains("`gy`") && e.contains("NaN"), "{e}");
        let e = st.push(s(0.5)).unwrap_err().to_string();
        assert!(
            e.contains("decreasing") && e.contains("previous sample at 1"),
            "{e}"
        );
        let e = st.push(s(1.0)).unwrap_err().to_string();
        assert!(e.contains("duplicate"), "{e}");
        st.push(s(1.2)).unwrap();
        assert_eq!(times(&st.window(1.2)), vec![100, 120]);
    }

    #[test]
    fn memory_is_bounded_without_frames() {
        let mut st = ImuStream::new();
        for i in 0..(MAX_BUFFERED + 10) {
            st.push(s(i as f64 * 1e-3)).unwrap();
        }
        assert_eq!(st.dropped(), 10);
        assert_eq!(st.buf.len(), MAX_BUFFERED);
    }
}
