//! `~/image_annotated`: each tracked frame drawn as `rotrack draw` draws it.

use std::collections::{HashMap, HashSet, VecDeque};

use rotrack_ros::msgs::{Header, Image, RosMessage};
use rotrack_ros::Serialization;

use crate::dds::{Cdr, Writer};

/// Draws each tracked frame for `~/image_annotated`.
pub(super) struct Annotator {
    pub(super) writer: Writer,
    pub(super) painter: rotrack_viz::Painter,
    pub(super) tails: HashMap<u64, VecDeque<(f64, f64)>>,
}

impl Annotator {
    pub(super) fn publish(
        &mut self,
        header: &Header,
        color: &rotrack_core::ColorImage,
        tracks: &[rotrack_core::TrackOutput],
    ) {
        let keep = self.painter.style().trail.max(1);
        for t in tracks {
            let tail = self.tails.entry(t.id).or_default();
            tail.push_back(t.bbox.center());
            while tail.len() > keep {
                tail.pop_front();
            }
        }
        let live: HashSet<u64> = tracks.iter().map(|t| t.id).collect();
        self.tails.retain(|id, _| live.contains(id));
        let scene = rotrack_viz::FrameScene {
            frame: tracks.first().map_or(0, |t| t.frame),
            tracks: tracks.to_vec(),
            masks: Vec::new(),
            trails: self
                .tails
                .iter()
                .map(|(id, t)| (*id, t.iter().copied().collect()))
                .collect(),
        };
        let mut img = color.clone();
        self.painter.paint(&mut img, &scene);
        let msg = Image {
            header: header.clone(),
            height: img.height,
            width: img.width,
            encoding: "rgb8".into(),
            is_bigendian: false,
            step: img.width * 3,
            data: &img.data,
        };
        if let Err(e) = self.writer.write(Cdr(msg.encode(Serialization::Cdr)), None) {
            tracing::warn!("cannot publish the annotated image: {e:?}");
        }
    }
}
