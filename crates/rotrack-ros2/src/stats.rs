//! What the node counts: frames in, processed, dropped, malformed messages by topic and kind,
//! latency percentiles, segmentation; logged periodically and written as JSON at exit.

use std::collections::BTreeMap;

use serde::Serialize;

/// Latency percentiles in milliseconds.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize)]
pub struct Percentiles {
    /// Median.
    pub p50: f64,
    /// 99th percentile.
    pub p99: f64,
    /// Largest.
    pub max: f64,
}

impl Percentiles {
    /// Of a list of milliseconds (zeros when empty; nearest-rank percentiles).
    pub fn of(values: &[f64]) -> Self {
        if values.is_empty() {
            return Percentiles::default();
        }
        let mut v = values.to_vec();
        v.sort_by(|a, b| a.total_cmp(b));
        let at = |q: f64| v[((v.len() - 1) as f64 * q).round() as usize];
        Percentiles {
            p50: at(0.5),
            p99: at(0.99),
            max: v[v.len() - 1],
        }
    }
}

/// The node's counters.
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct NodeStats {
    /// Colour frames received.
    pub frames_in: u64,
    /// Frames tracked and published.
    pub processed: u64,
    /// Frames skipped because a newer one was ready (not with `--no-drop`).
    pub dropped: u64,
    /// Frames tracked without depth (none within the pairing tolerance in time).
    pub without_depth: u64,
    /// Frames tracked before an IMU sample past their time had arrived (waited the limit).
    pub imu_incomplete: u64,
    /// Frames tracked with no detections message of their stamp (waited the limit).
    pub detections_missing: u64,
    /// Malformed messages: topic → kind → count.
    pub malformed: BTreeMap<String, BTreeMap<String, u64>>,
    /// Receive of the colour image → outputs published, ms.
    pub latency_ms: Percentiles,
    /// Image stamp → outputs published, ms, over the frames whose stamp was within the last minute
    /// of this machine's clock (a live camera on a synchronised clock; zeros for a replay).
    pub stamp_latency_ms: Percentiles,
    /// Segmentation requests (asynchronous segmenter).
    pub segment_requests: u64,
    /// Segmentations completed.
    pub segment_done: u64,
    /// IMU samples received.
    pub imu_in: u64,
    /// Times the source restarted (stamps jumped back more than a second) and tracking began anew.
    pub restarts: u64,
}

impl NodeStats {
    /// Counts one malformed message; returns whether it is the first of its kind on its topic
    /// (the node logs only those).
    pub fn malformed(&mut self, topic: &str, kind: &str) -> bool {
        let n = self
            .malformed
            .entry(topic.to_string())
            .or_default()
            .entry(kind.to_string())
            .or_default();
        *n += 1;
        *n == 1
    }

    /// Total malformed messages.
    pub fn malformed_total(&self) -> u64 {
        self.malformed.values().flat_map(|m| m.values()).sum()
    }

    /// One log line.
    pub fn line(&self) -> String {
        format!(
            "frames in {}, processed {}, dropped {}, malformed {}, latency p50 {:.1} ms p99 {:.1} ms, segmentation {}/{}",
            self.frames_in,
            self.processed,
            self.dropped,
            self.malformed_total(),
            self.latency_ms.p50,
            self.latency_ms.p99,
            self.segment_done,
            self.segment_requests
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn percentiles_and_malformed_counts() {
        let p = Percentiles::of(&[5.0, 1.0, 3.0, 2.0, 4.0]);
        assert_eq!((p.p50, p.p99, p.max), (3.0, 5.0, 5.0));
        assert_eq!(Percentiles::of(&[]).p50, 0.0);
        let mut s = NodeStats::default();
        assert!(s.malformed("/a", "nan"));
        assert!(!s.malformed("/a", "nan"));
        assert!(s.malformed("/a", "size"));
        assert_eq!(s.malformed_total(), 3);
        let j = serde_json::to_value(&s).unwrap();
        assert_eq!(j["malformed"]["/a"]["nan"], 2);
    }
}
