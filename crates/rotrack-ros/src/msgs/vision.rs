//! `vision_msgs` 4.x detections (ROS 2 only) and the `geometry_msgs` poses they carry: the
//! structs and their [`RosMessage`] codecs.
//!
//! ROS 1's vision_msgs has another layout (an `id` integer in the hypothesis, a
//! `geometry_msgs/Pose2D` centre, a `source_img`), so these types have no ROS 1 name or MD5 sum
//! ([`RosMessage::ROS2_ONLY`]). Encoding or decoding them with [`Serialization::Ros1`] applies the
//! ROS 1 wire rules (packed, strings without NUL, a header `seq`) to the ROS 2 fields: a
//! self-consistent form for ROS 1 containers, not a ROS 1 vision_msgs message.

use crate::container::Serialization;
use crate::msgs::types::{Header, MsgError, RosMessage};
use crate::msgs::wire::{Reader, Writer};

/// `geometry_msgs/Pose`: a `Point` and a `Quaternion`.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Pose {
    /// Position `x y z` (metres).
    pub position: [f64; 3],
    /// Orientation quaternion `x y z w` (the default is all zeros, not ROS 2's identity).
    pub orientation: [f64; 4],
}

/// `geometry_msgs/PoseWithCovariance`.
#[derive(Debug, Clone, PartialEq)]
pub struct PoseWithCovariance {
    /// The pose.
    pub pose: Pose,
    /// Row-major 6x6 covariance of `x y z` and the rotations about `X Y Z`.
    pub covariance: [f64; 36],
}

impl Default for PoseWithCovariance {
    /// The zero pose with a zero covariance.
    fn default() -> Self {
        PoseWithCovariance {
            pose: Pose::default(),
            covariance: [0.0; 36],
        }
    }
}

/// `vision_msgs/ObjectHypothesisWithPose`, its `hypothesis: ObjectHypothesis` flattened into
/// `class_id` and `score` (the wire order is the same).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct ObjectHypothesisWithPose {
    /// `hypothesis.class_id`: the class, as a string.
    pub class_id: String,
    /// `hypothesis.score`: the confidence, by convention in `[0, 1]`.
    pub score: f64,
    /// The pose of the object under this hypothesis.
    pub pose: PoseWithCovariance,
}

/// `vision_msgs/BoundingBox2D` (pixels), its `center: vision_msgs/Pose2D` flattened.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct BoundingBox2D {
    /// `center.position` `x y` (x right, y down).
    pub center: [f64; 2],
    /// `center.theta`: the rotation about the centre in radians, counterclockwise.
    pub theta: f64,
    /// Full width.
    pub size_x: f64,
    /// Full height.
    pub size_y: f64,
}

/// `vision_msgs/Detection2D`.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Detection2D {
    /// Header (that of the source image).
    pub header: Header,
    /// Class hypotheses.
    pub results: Vec<ObjectHypothesisWithPose>,
    /// The box.
    pub bbox: BoundingBox2D,
    /// Track id kept across messages (may be empty).
    pub id: String,
}

/// `vision_msgs/Detection2DArray`.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Detection2DArray {
    /// Header.
    pub header: Header,
    /// The detections.
    pub detections: Vec<Detection2D>,
}

/// `vision_msgs/BoundingBox3D` (metres).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct BoundingBox3D {
    /// The pose of the box centre.
    pub center: Pose,
    /// Full extent along the box axes, a `geometry_msgs/Vector3`.
    pub size: [f64; 3],
}

/// `vision_msgs/Detection3D`.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Detection3D {
    /// Header.
    pub header: Header,
    /// Class hypotheses.
    pub results: Vec<ObjectHypothesisWithPose>,
    /// The box.
    pub bbox: BoundingBox3D,
    /// Track id kept across messages (may be empty).
    pub id: String,
}

/// `vision_msgs/Detection3DArray`.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Detection3DArray {
    /// Header.
    pub header: Header,
    /// The detections.
    pub detections: Vec<Detection3D>,
}

/// The fewest bytes a header takes in either serialisation (an empty frame id, CDR).
pub(crate) const MIN_HEADER: usize = 8 + 4;
/// The fewest bytes of one `ObjectHypothesisWithPose`: an empty class id, the score, 43 f64.
const MIN_HYPOTHESIS: usize = 4 + 8 + 7 * 8 + 36 * 8;
/// The fewest bytes of one `Detection2D`.
const MIN_DETECTION2D: usize = MIN_HEADER + 4 + 5 * 8 + 4;
/// The fewest bytes of one `Detection3D`.
const MIN_DETECTION3D: usize = MIN_HEADER + 4 + 10 * 8 + 4;

pub(crate) fn read_pose(r: &mut Reader<'_>, field: &'static str) -> Result<Pose, MsgError> {
    Ok(Pose {
        position: r.f64_array(field)?,
        orientation: r.quaternion(field)?,
    })
}

pub(crate) fn write_pose(w: &mut Writer, p: &Pose) {
    w.f64s(&p.position);
    w.f64s(&p.orientation);
}

fn read_hypothesis(r: &mut Reader<'_>) -> Result<ObjectHypothesisWithPose, MsgError> {
    Ok(ObjectHypothesisWithPose {
        class_id: r.string("results.hypothesis.class_id")?,
        score: r.f64("results.hypothesis.score")?,
        pose: PoseWithCovariance {
            pose: read_pose(r, "results.pose.pose")?,
            covariance: r.f64_array("results.pose.covariance")?,
        },
    })
}

fn write_hypothesis(w: &mut Writer, h: &ObjectHypothesisWithPose) {
    w.string(&h.class_id);
    w.f64(h.score);
    write_pose(w, &h.pose.pose);
    w.f64s(&h.pose.covariance);
}

fn read_detection2d(r: &mut Reader<'_>) -> Result<Detection2D, MsgError> {
    Ok(Detection2D {
        header: r.header()?,
        results: r.seq("results", MIN_HYPOTHESIS, read_hypothesis)?,
        bbox: BoundingBox2D {
            center: r.f64_array("bbox.center.position")?,
            theta: r.f64("bbox.center.theta")?,
            size_x: r.f64("bbox.size_x")?,
            size_y: r.f64("bbox.size_y")?,
        },
        id: r.string("id")?,
    })
}

fn write_detection2d(w: &mut Writer, d: &Detection2D) {
    w.header(&d.header);
    w.seq(&d.results, write_hypothesis);
    w.f64s(&d.bbox.center);
    w.f64(d.bbox.theta);
    w.f64(d.bbox.size_x);
    w.f64(d.bbox.size_y);
    w.string(&d.id);
}

fn read_detection3d(r: &mut Reader<'_>) -> Result<Detection3D, MsgError> {
    Ok(Detection3D {
        header: r.header()?,
        results: r.seq("results", MIN_HYPOTHESIS, read_hypothesis)?,
        bbox: BoundingBox3D {
            center: read_pose(r, "bbox.center")?,
            size: r.vector3("bbox.size")?,
        },
        id: r.string("id")?,
    })
}

fn write_detection3d(w: &mut Writer, d: &Detection3D) {
    w.header(&d.header);
    w.seq(&d.results, write_hypothesis);
    write_pose(w, &d.bbox.center);
    w.f64s(&d.bbox.size);
    w.string(&d.id);
}

/// A rough encoded size of one detection with `results` hypotheses (for the writer's capacity).
fn detection_capacity(results: usize) -> usize {
    128 + 400 * results
}

/// The `RosMessage` impls of a detection type and its array (vision_msgs 4.x, ROS 2 only): the
/// two differ only in the box, which their read/write functions and definition macros carry.
macro_rules! detection_messages {
    ($elem:ident, $array:ident, $elem_name:literal, $array_name:literal, $read:ident, $write:ident,
     $min:ident, $fields:ident, $deps:ident) => {
        impl<'a> RosMessage<'a> for $elem {
            const ROS2_TYPE: &'static str = concat!("vision_msgs/msg/", $elem_name);
            /// None: ROS 2 only.
            const ROS1_TYPE: &'static str = "";
            /// None: ROS 2 only.
            const ROS1_MD5: &'static str = "";
            const ROS2_DEFINITION: &'static str = concat!($fields!(), ros2_header!(), $deps!());
            /// None: ROS 2 only.
            const ROS1_DEFINITION: &'static str = "";
            const ROS2_ONLY: bool = true;

            fn decode(ser: Serialization, bytes: &'a [u8]) -> Result<Self, MsgError> {
                $read(&mut Reader::new(ser, bytes)?)
            }

            fn encode(&self, ser: Serialization) -> Vec<u8> {
                let mut w = Writer::new(ser, detection_capacity(self.results.len()));
                $write(&mut w, self);
                w.buf
            }
        }

        impl<'a> RosMessage<'a> for $array {
            const ROS2_TYPE: &'static str = concat!("vision_msgs/msg/", $array_name);
            /// None: ROS 2 only.
            const ROS1_TYPE: &'static str = "";
            /// None: ROS 2 only.
            const ROS1_MD5: &'static str = "";
            const ROS2_DEFINITION: &'static str = concat!(
                "std_msgs/Header header\n",
                $elem_name,
                "[] detections\n",
                ros2_header!(),
                sep!(),
                "MSG: vision_msgs/",
                $elem_name,
                "\n",
                $fields!(),
                $deps!()
            );
            /// None: ROS 2 only.
            const ROS1_DEFINITION: &'static str = "";
            const ROS2_ONLY: bool = true;

            fn decode(ser: Serialization, bytes: &'a [u8]) -> Result<Self, MsgError> {
                let mut r = Reader::new(ser, bytes)?;
                Ok($array {
                    header: r.header()?,
                    detections: r.seq("detections", $min, $read)?,
                })
            }

            fn encode(&self, ser: Serialization) -> Vec<u8> {
                let cap = self
                    .detections
                    .iter()
                    .map(|d| detection_capacity(d.results.len()))
                    .sum::<usize>();
                let mut w = Writer::new(ser, 64 + cap);
                w.header(&self.header);
                w.seq(&self.detections, $write);
                w.buf
            }
        }
    };
}

detection_messages!(
    Detection2D,
    Detection2DArray,
    "Detection2D",
    "Detection2DArray",
    read_detection2d,
    write_detection2d,
    MIN_DETECTION2D,
    detection2d_fields,
    detection2d_deps
);
detection_messages!(
    Detection3D,
    Detection3DArray,
    "Detection3D",
    "Detection3DArray",
    read_detection3d,
    write_detection3d,
    MIN_DETECTION3D,
    detection3d_fields,
    detection3d_deps
);
