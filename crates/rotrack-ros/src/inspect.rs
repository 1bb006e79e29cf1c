//! Per-topic statistics of a recording, for `rotrack inspect`.

use std::collections::HashMap;

use rotrack_core::Result;

use crate::container::{Container, TopicInfo};
use crate::msgs::{self, CompressedImage, Image, RosMessage};
use crate::topics::{CAMERA_INFO, COMPRESSED, IMAGE, IMU};

/// What one topic holds.
#[derive(Debug, Clone, PartialEq)]
pub struct TopicStats {
    /// The topic.
    pub topic: TopicInfo,
    /// Messages seen in the pass.
    pub messages: u64,
    /// First and last stamp (header stamp where the type has a header, else log time), ns.
    pub span_ns: Option<(i64, i64)>,
    /// Whether `span_ns` is from header stamps.
    pub header_stamps: bool,
    /// Image size and encoding (from the first message), for image topics.
    pub image: Option<(u32, u32, String)>,
    /// Messages whose stamp did not increase.
    pub non_monotonic: u64,
}

impl TopicStats {
    /// Messages per second over the span.
    pub fn rate_hz(&self) -> Option<f64> {
        let (a, b) = self.span_ns?;
        (b > a && self.messages > 1).then(|| (self.messages - 1) as f64 * 1e9 / (b - a) as f64)
    }
}

fn has_header(base: &str) -> bool {
    [IMAGE, COMPRESSED, CAMERA_INFO, IMU].contains(&base)
}

/// One pass over every message: counts, stamp spans, rates and image formats per topic.
pub fn topic_stats(c: &dyn Container) -> Result<Vec<TopicStats>> {
    let mut stats: Vec<TopicStats> = c
        .topics()
        .iter()
        .map(|t| TopicStats {
            topic: t.clone(),
            messages: 0,
            span_ns: None,
            header_stamps: t.serialization.is_some() && has_header(&t.base_type()),
            image: None,
            non_monotonic: 0,
        })
        .collect();
    let bases: Vec<String> = c.topics().iter().map(|t| t.base_type()).collect();
    let mut last: HashMap<usize, i64> = HashMap::new();
    c.for_each(&|_| true, &mut |m| {
        let st = &mut stats[m.topic];
        st.messages += 1;
        let base = bases[m.topic].as_str();
        let stamp = match (st.topic.serialization, st.header_stamps) {
            (Some(s), true) => msgs::header_stamp_ns(s, m.data).unwrap_or(m.log_time_ns as i64),
            _ => m.log_time_ns as i64,
        };
        if let Some(p) = last.insert(m.topic, stamp) {
            if stamp <= p {
                st.non_monotonic += 1;
            }
        }
        st.span_ns = Some(match st.span_ns {
            None => (stamp, stamp),
            Some((a, b)) => (a.min(stamp), b.max(stamp)),
        });
        if st.image.is_none() {
            if let Some(s) = st.topic.serialization {
                if base == IMAGE {
                    if let Ok(i) = Image::decode(s, m.data) {
                        st.image = Some((i.width, i.height, i.encoding));
                    }
                } else if base == COMPRESSED {
                    if let Ok(i) = CompressedImage::decode(s, m.data) {
                        let size = crate::images::compressed_size(&i).unwrap_or((0, 0));
                        st.image = Some((size.0, size.1, i.format));
                    }
                }
            }
        }
        Ok(true)
    })?;
    Ok(stats)
}
