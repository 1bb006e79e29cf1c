//! Frames from topics: colour paired with the depth image of nearest stamp (within a tolerance),
//! held until its IMU window and its detections are complete, and, unless frames must not be
//! dropped, the newest ready frame chosen when the tracker fell behind.
//!
//! All decisions are made on header stamps (integer nanoseconds); wall time only bounds how long
//! a frame waits for a partner that may never come.

use std::collections::{BTreeMap, VecDeque};
use std::time::{Duration, Instant};

use rotrack_core::Detection;

use crate::dds::Cdr;

/// Most colour frames held (a tracker that far behind drops the oldest, counted).
pub const MAX_PENDING: usize = 256;
const MAX_DEPTH: usize = 64;
const MAX_DETECTIONS: usize = 512;

/// One image message, not decoded yet.
#[derive(Debug, Clone)]
pub struct ImageMsg {
    /// Header stamp, ns.
    pub stamp_ns: i64,
    /// Header frame id.
    pub frame_id: String,
    /// The message.
    pub bytes: Cdr,
    /// `sensor_msgs/CompressedImage` rather than `Image`.
    pub compressed: bool,
    /// When it was received.
    pub arrived: Instant,
}

/// How frames are assembled.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AssembleOptions {
    /// Depth farther than this from the colour stamp does not pair.
    pub depth_tolerance_ns: i64,
    /// Longest a frame waits for its depth, IMU or detections.
    pub wait: Duration,
    /// Every frame in order (no newest-frame skipping).
    pub no_drop: bool,
    /// Wait for depth.
    pub want_depth: bool,
    /// Wait for a detections message of the same stamp.
    pub want_detections: bool,
    /// Wait for an IMU sample at or after `stamp + this` (the clock offset plus the window's
    /// look-ahead), when the IMU is in use.
    pub imu_margin_ns: Option<i64>,
}

/// A frame ready to track.
#[derive(Debug, Clone)]
pub struct Assembled {
    /// The colour image.
    pub color: ImageMsg,
    /// Its depth image, when one paired.
    pub depth: Option<ImageMsg>,
    /// Its detections, when a message of its stamp came.
    pub detections: Option<Vec<Detection>>,
    /// Whether an IMU sample past its window had arrived.
    pub imu_complete: bool,
}

/// Holds the messages until frames are complete.
#[derive(Debug)]
pub struct Assembler {
    /// The rules.
    pub opts: AssembleOptions,
    colors: VecDeque<ImageMsg>,
    depths: VecDeque<ImageMsg>,
    detections: BTreeMap<i64, Vec<Detection>>,
    imu_last_ns: Option<i64>,
    last_color_ns: Option<i64>,
    dropped: u64,
    /// With `no_drop`: since when the oldest frame has been first in line (its wait starts
    /// then, not when it arrived behind a slow tracker).
    head_since: Option<(i64, Instant)>,
}

impl Assembler {
    /// An empty assembler.
    pub fn new(opts: AssembleOptions) -> Self {
        Assembler {
            opts,
            colors: VecDeque::new(),
            depths: VecDeque::new(),
            detections: BTreeMap::new(),
            imu_last_ns: None,
            last_color_ns: None,
            dropped: 0,
            head_since: None,
        }
    }

    /// Frames dropped so far (newest-frame skipping and overflow).
    pub fn dropped(&self) -> u64 {
        self.dropped
    }

    /// The newest colour stamp accepted.
    pub fn last_color_ns(&self) -> Option<i64> {
        self.last_color_ns
    }

    /// Colour frames waiting.
    pub fn pending(&self) -> usize {
        self.colors.len()
    }

    /// Adds a colour image; refused (with the reason) when its stamp does not come after the
    /// previous one's.
    pub fn push_color(&mut self, m: ImageMsg) -> Result<(), String> {
        if let Some(prev) = self.last_color_ns.filter(|&p| m.stamp_ns <= p) {
            return Err(format!(
                "stamp {} ns does not come after the previous image's {prev} ns",
                m.stamp_ns
            ));
        }
        self.last_color_ns = Some(m.stamp_ns);
        self.colors.push_back(m);
        while self.colors.len() > MAX_PENDING {
            self.colors.pop_front();
            self.dropped += 1;
        }
        Ok(())
    }

    /// Adds a depth image (older than the newest held one: refused).
    pub fn push_depth(&mut self, m: ImageMsg) -> Result<(), String> {
        if let Some(prev) = self.depths.back().filter(|p| m.stamp_ns <= p.stamp_ns) {
            return Err(format!(
                "stamp {} ns does not come after the previous depth image's {} ns",
                m.stamp_ns, prev.stamp_ns
            ));
        }
        self.depths.push_back(m);
        while self.depths.len() > MAX_DEPTH {
            self.depths.pop_front();
        }
        Ok(())
    }

    /// Adds the detections of the frame stamped `stamp_ns`.
    pub fn push_detections(&mut self, stamp_ns: i64, d: Vec<Detection>) {
        self.detections.insert(stamp_ns, d);
        while self.detections.len() > MAX_DETECTIONS {
            self.detections.pop_first();
        }
    }

    /// Notes an IMU sample's stamp (camera clock... as received: IMU clock).
    pub fn imu_seen(&mut self, stamp_ns: i64) {
        self.imu_last_ns = Some(self.imu_last_ns.map_or(stamp_ns, |p| p.max(stamp_ns)));
    }

    fn best_depth(&self, stamp: i64) -> Option<usize> {
        let tol = self.opts.depth_tolerance_ns;
        self.depths
            .iter()
            .enumerate()
            .filter(|(_, d)| (d.stamp_ns - stamp).abs() <= tol)
            .min_by_key(|(_, d)| (d.stamp_ns - stamp).abs())
            .map(|(i, _)| i)
    }

    /// When `c`'s wait began: its arrival, or with `no_drop` the moment it became first in line.
    fn wait_start(&self, c: &ImageMsg) -> Instant {
        match self.head_since {
            Some((stamp, at)) if self.opts.no_drop && stamp == c.stamp_ns => at.max(c.arrived),
            _ => c.arrived,
        }
    }

    fn ready(&self, c: &ImageMsg, now: Instant) -> bool {
        let waited = now.saturating_duration_since(self.wait_start(c)) >= self.opts.wait;
        if waited {
            return true;
        }
        let depth_ok = !self.opts.want_depth
            || (self.best_depth(c.stamp_ns).is_some()
                && self.depths.back().is_some_and(|d| d.stamp_ns >= c.stamp_ns));
        let imu_ok = match self.opts.imu_margin_ns {
            None => true,
            Some(m) => self.imu_last_ns.is_some_and(|t| t >= c.stamp_ns + m),
        };
        let dets_ok = !self.opts.want_detections || self.detections.contains_key(&c.stamp_ns);
        depth_ok && imu_ok && dets_ok
    }

    /// The next frame to track at wall time `now`, if one is ready: the oldest with `no_drop`,
    /// else the newest ready one (the older ones are dropped and counted).
    pub fn next(&mut self, now: Instant) -> Option<Assembled> {
        if let Some(front) = self.colors.front() {
            if self.head_since.is_none_or(|(s, _)| s != front.stamp_ns) {
                self.head_since = Some((front.stamp_ns, now));
            }
        }
        let pick = if self.opts.no_drop {
            self.colors
                .front()
                .filter(|c| self.ready(c, now))
                .map(|_| 0)
        } else {
            (0..self.colors.len())
                .rev()
                .find(|&i| self.ready(&self.colors[i], now))
        }?;
        for _ in 0..pick {
            self.colors.pop_front();
            self.dropped += 1;
        }
        let color = self.colors.pop_front()?;
        let stamp = color.stamp_ns;
        let depth = self.best_depth(stamp).map(|i| {
            let d = self.depths[i].clone();
            self.depths.drain(..=i);
            d
        });
        let detections = self.detections.remove(&stamp);
        self.detections = self.detections.split_off(&(stamp + 1));
        let imu_complete = match self.opts.imu_margin_ns {
            None => true,
            Some(m) => self.imu_last_ns.is_some_and(|t| t >= stamp + m),
        };
        Some(Assembled {
            color,
            depth,
            detections,
            imu_complete,
        })
    }

    /// When the oldest waiting frame stops waiting (for the node's poll timeout).
    pub fn deadline(&self) -> Option<Instant> {
        self.colors
            .front()
            .map(|c| self.wait_start(c) + self.opts.wait)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn img(stamp_ns: i64, at: Instant) -> ImageMsg {
        ImageMsg {
            stamp_ns,
            frame_id: "cam".into(),
            bytes: Cdr(Vec::new()),
            compressed: false,
            arrived: at,
        }
    }

    fn opts(no_drop: bool) -> AssembleOptions {
        AssembleOptions {
            depth_tolerance_ns: 16_000_000,
            wait: Duration::from_millis(500),
            no_drop,
            want_depth: true,
            want_detections: false,
            imu_margin_ns: Some(0),
        }
    }

    #[test]
    fn a_frame_waits_for_depth_at_or_after_it_and_for_the_imu() {
        let t = Instant::now();
        let mut a = Assembler::new(opts(true));
        a.push_color(img(100_000_000, t)).unwrap();
        assert!(a.next(t).is_none(), "no depth yet");
        a.push_depth(img(95_000_000, t)).unwrap();
        assert!(a.next(t).is_none(), "a nearer depth may still come");
        a.push_depth(img(101_000_000, t)).unwrap();
        assert!(a.next(t).is_none(), "IMU window not complete");
        a.imu_seen(100_000_000);
        let f = a.next(t).unwrap();
        assert_eq!(f.depth.unwrap().stamp_ns, 101_000_000);
        assert!(f.imu_complete);
        assert!(a.next(t).is_none());
    }

    #[test]
    fn waiting_is_bounded_and_far_depth_does_not_pair() {
        let t = Instant::now();
        let mut a = Assembler::new(opts(true));
        a.push_color(img(100_000_000, t)).unwrap();
        a.push_depth(img(150_000_000, t)).unwrap();
        assert!(a.next(t).is_none());
        let f = a.next(t + Duration::from_millis(600)).unwrap();
        assert!(f.depth.is_none(), "50 ms is beyond the 16 ms tolerance");
        assert!(!f.imu_complete);
    }

    #[test]
    fn with_no_drop_a_frame_waits_from_when_it_is_first_in_line() {
        let t = Instant::now();
        let mut a = Assembler::new(AssembleOptions {
            want_depth: false,
            imu_margin_ns: None,
            want_detections: true,
            ..opts(true)
        });
        a.push_color(img(10, t)).unwrap();
        a.push_color(img(20, t)).unwrap();
        a.push_detections(10, vec![]);
        // The tracker was busy for 3 s: frame 10 goes, frame 20 becomes first in line only now
        // and still waits for its detections instead of going without them.
        let late = t + Duration::from_secs(3);
        assert_eq!(a.next(late).unwrap().color.stamp_ns, 10);
        assert!(a.next(late).is_none());
        assert!(a.next(late + Duration::from_millis(100)).is_none());
        let f = a.next(late + Duration::from_millis(600)).unwrap();
        assert!(f.detections.is_none(), "after its own wait it goes without");
    }

    #[test]
    fn newest_ready_frame_wins_unless_no_drop() {
        let t = Instant::now();
        for no_drop in [false, true] {
            let mut a = Assembler::new(AssembleOptions {
                want_depth: false,
                imu_margin_ns: None,
                ..opts(no_drop)
            });
            for i in 1..=3 {
                a.push_color(img(i * 33_000_000, t)).unwrap();
            }
            let f = a.next(t).unwrap();
            if no_drop {
                assert_eq!(f.color.stamp_ns, 33_000_000);
                assert_eq!(a.dropped(), 0);
                assert_eq!(a.pending(), 2);
            } else {
                assert_eq!(f.color.stamp_ns, 99_000_000);
                assert_eq!(a.dropped(), 2);
                assert_eq!(a.pending(), 0);
            }
        }
    }

    #[test]
    fn detections_match_by_exact_stamp_and_stamps_must_increase() {
        let t = Instant::now();
        let mut a = Assembler::new(AssembleOptions {
            want_depth: false,
            want_detections: true,
            imu_margin_ns: None,
            ..opts(true)
        });
        a.push_color(img(10, t)).unwrap();
        assert!(a.push_color(img(10, t)).is_err());
        assert!(a.push_color(img(5, t)).is_err());
        a.push_detections(9, vec![]);
        assert!(a.next(t).is_none());
        a.push_detections(
            10,
            vec![Detection::new(
                rotrack_core::BBox::from_tlwh(0.0, 0.0, 1.0, 1.0),
                0.9,
            )],
        );
        let f = a.next(t).unwrap();
        assert_eq!(f.detections.unwrap().len(), 1);
    }
}
