//! `visualization_msgs/Marker` and `MarkerArray` as ROS 2 Humble and Jazzy define them (the same
//! fields in both; Jazzy adds the `ARROW_STRIP` type): the structs and their [`RosMessage`] codecs.
//!
//! ROS 2 only ([`RosMessage::ROS2_ONLY`]): ROS 1's Marker has no texture or mesh-file fields and a
//! ROS 1 `duration`. [`Serialization::Ros1`] applies the ROS 1 wire rules to these ROS 2 fields.

use crate::container::Serialization;
use crate::msgs::types::{Header, MsgError, RosMessage};
use crate::msgs::vision::{read_pose, write_pose, Pose, MIN_HEADER};
use crate::msgs::wire::{Reader, Writer};

/// `sensor_msgs/CompressedImage` as a marker's texture (owned, unlike [`super::CompressedImage`]).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct MarkerTexture {
    /// Header.
    pub header: Header,
    /// `jpeg`, `png`, ...
    pub format: String,
    /// The compressed bytes.
    pub data: Vec<u8>,
}

/// `visualization_msgs/MeshFile`: a mesh sent inside the message.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct MeshFile {
    /// File name (its extension picks the parser).
    pub filename: String,
    /// The file's bytes.
    pub data: Vec<u8>,
}

/// `visualization_msgs/Marker` (ROS 2).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Marker {
    /// Header (frame and stamp of the pose).
    pub header: Header,
    /// Namespace; with `id` it names the marker.
    pub ns: String,
    /// Id within the namespace.
    pub id: i32,
    /// The `type` field: [`Marker::ARROW`] ... [`Marker::ARROW_STRIP`].
    pub kind: i32,
    /// [`Marker::ADD`] (= `MODIFY`), [`Marker::DELETE`] or [`Marker::DELETEALL`].
    pub action: i32,
    /// Pose in the header's frame.
    pub pose: Pose,
    /// Scale `x y z` (`1 1 1` is the default size).
    pub scale: [f64; 3],
    /// `std_msgs/ColorRGBA` `r g b a`, each in `[0, 1]`.
    pub color: [f32; 4],
    /// `lifetime` (`builtin_interfaces/Duration`) in nanoseconds; 0 is forever. Encoded exactly
    /// within ±2³¹ s, saturated beyond.
    pub lifetime_ns: i64,
    /// Retransform into its frame every time step.
    pub frame_locked: bool,
    /// `geometry_msgs/Point[]` for the list and strip types.
    pub points: Vec<[f64; 3]>,
    /// Per-point colours (empty, or as many as `points`).
    pub colors: Vec<[f32; 4]>,
    /// Texture URI (`embedded://name` to use `texture`).
    pub texture_resource: String,
    /// An embedded texture image.
    pub texture: MarkerTexture,
    /// `visualization_msgs/UVCoordinate[]` `u v`: texture coordinates of the vertices.
    pub uv_coordinates: Vec<[f32; 2]>,
    /// Text of [`Marker::TEXT_VIEW_FACING`] markers.
    pub text: String,
    /// Mesh URI of [`Marker::MESH_RESOURCE`] markers (`embedded://name` to use `mesh_file`).
    pub mesh_resource: String,
    /// An embedded mesh.
    pub mesh_file: MeshFile,
    /// Use the mesh's own materials.
    pub mesh_use_embedded_materials: bool,
}

impl Marker {
    /// `type`: an arrow.
    pub const ARROW: i32 = 0;
    /// `type`: a box.
    pub const CUBE: i32 = 1;
    /// `type`: a sphere (ellipsoid by `scale`).
    pub const SPHERE: i32 = 2;
    /// `type`: a cylinder.
    pub const CYLINDER: i32 = 3;
    /// `type`: a line through `points`.
    pub const LINE_STRIP: i32 = 4;
    /// `type`: a segment per pair of `points`.
    pub const LINE_LIST: i32 = 5;
    /// `type`: a cube per point.
    pub const CUBE_LIST: i32 = 6;
    /// `type`: a sphere per point.
    pub const SPHERE_LIST: i32 = 7;
    /// `type`: a square per point.
    pub const POINTS: i32 = 8;
    /// `type`: `text` facing the viewer.
    pub const TEXT_VIEW_FACING: i32 = 9;
    /// `type`: the mesh of `mesh_resource`.
    pub const MESH_RESOURCE: i32 = 10;
    /// `type`: a triangle per three `points`.
    pub const TRIANGLE_LIST: i32 = 11;
    /// `type`: arrows along `points` (added in Jazzy; not in Humble's definition).
    pub const ARROW_STRIP: i32 = 12;
    /// `action`: add or modify.
    pub const ADD: i32 = 0;
    /// `action`: the same as [`Marker::ADD`].
    pub const MODIFY: i32 = 0;
    /// `action`: delete the marker of this `ns` and `id`.
    pub const DELETE: i32 = 2;
    /// `action`: delete all markers (of `ns` if set).
    pub const DELETEALL: i32 = 3;
}

/// `visualization_msgs/MarkerArray`.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct MarkerArray {
    /// The markers.
    pub markers: Vec<Marker>,
}

/// The fewest bytes one `Marker` takes in either serialisation (empty strings and sequences).
const MIN_MARKER: usize = MIN_HEADER // header
    + 4 // ns
    + 3 * 4 // id, type, action
    + 7 * 8 // pose
    + 3 * 8 // scale
    + 4 * 4 // color
    + 8 // lifetime
    + 1 // frame_locked
    + 4 + 4 // points, colors
    + 4 // texture_resource
    + MIN_HEADER + 4 + 4 // texture
    + 4 + 4 + 4 // uv_coordinates, text, mesh_resource
    + 4 + 4 // mesh_file
    + 1; // mesh_use_embedded_materials

fn read_marker(r: &mut Reader<'_>) -> Result<Marker, MsgError> {
    Ok(Marker {
        header: r.header()?,
        ns: r.string("ns")?,
        id: r.i32("id")?,
        kind: r.i32("type")?,
        action: r.i32("action")?,
        pose: read_pose(r, "pose")?,
        scale: r.vector3("scale")?,
        color: r.f32_array("color")?,
        lifetime_ns: r.duration("lifetime")?,
        frame_locked: r.bool("frame_locked")?,
        points: r.seq("points", 3 * 8, |r| r.f64_array("points"))?,
        colors: r.seq("colors", 4 * 4, |r| r.f32_array("colors"))?,
        texture_resource: r.string("texture_resource")?,
        texture: MarkerTexture {
            header: r.header()?,
            format: r.string("texture.format")?,
            data: r.bytes("texture.data")?.to_vec(),
        },
        uv_coordinates: r.seq("uv_coordinates", 2 * 4, |r| r.f32_array("uv_coordinates"))?,
        text: r.string("text")?,
        mesh_resource: r.string("mesh_resource")?,
        mesh_file: MeshFile {
            filename: r.string("mesh_file.filename")?,
            data: r.bytes("mesh_file.data")?.to_vec(),
        },
        mesh_use_embedded_materials: r.bool("mesh_use_embedded_materials")?,
    })
}

fn write_marker(w: &mut Writer, m: &Marker) {
    w.header(&m.header);
    w.string(&m.ns);
    w.i32(m.id);
    w.i32(m.kind);
    w.i32(m.action);
    write_pose(w, &m.pose);
    w.f64s(&m.scale);
    w.f32s(&m.color);
    w.duration(m.lifetime_ns);
    w.bool(m.frame_locked);
    w.seq(&m.points, |w, p| w.f64s(p));
    w.seq(&m.colors, |w, c| w.f32s(c));
    w.string(&m.texture_resource);
    w.header(&m.texture.header);
    w.string(&m.texture.format);
    w.bytes(&m.texture.data);
    w.seq(&m.uv_coordinates, |w, uv| w.f32s(uv));
    w.string(&m.text);
    w.string(&m.mesh_resource);
    w.string(&m.mesh_file.filename);
    w.bytes(&m.mesh_file.data);
    w.bool(m.mesh_use_embedded_materials);
}

/// A rough encoded size of one marker (for the writer's capacity).
fn marker_capacity(m: &Marker) -> usize {
    256 + 24 * m.points.len()
        + 16 * m.colors.len()
        + 8 * m.uv_coordinates.len()
        + m.texture.data.len()
        + m.mesh_file.data.len()
        + m.text.len()
}

impl<'a> RosMessage<'a> for Marker {
    const ROS2_TYPE: &'static str = "visualization_msgs/msg/Marker";
    /// None: ROS 2 only.
    const ROS1_TYPE: &'static str = "";
    /// None: ROS 2 only.
    const ROS1_MD5: &'static str = "";
    const ROS2_DEFINITION: &'static str = concat!(marker_fields!(), ros2_header!(), marker_deps!());
    /// None: ROS 2 only.
    const ROS1_DEFINITION: &'static str = "";
    const ROS2_ONLY: bool = true;

    fn decode(ser: Serialization, bytes: &'a [u8]) -> Result<Self, MsgError> {
        read_marker(&mut Reader::new(ser, bytes)?)
    }

    fn encode(&self, ser: Serialization) -> Vec<u8> {
        let mut w = Writer::new(ser, marker_capacity(self));
        write_marker(&mut w, self);
        w.buf
    }
}

impl<'a> RosMessage<'a> for MarkerArray {
    const ROS2_TYPE: &'static str = "visualization_msgs/msg/MarkerArray";
    /// None: ROS 2 only.
    const ROS1_TYPE: &'static str = "";
    /// None: ROS 2 only.
    const ROS1_MD5: &'static str = "";
    const ROS2_DEFINITION: &'static str = concat!(
        "Marker[] markers\n",
        sep!(),
        "MSG: visualization_msgs/Marker\n",
        marker_fields!(),
        ros2_header!(),
        marker_deps!()
    );
    /// None: ROS 2 only.
    const ROS1_DEFINITION: &'static str = "";
    const ROS2_ONLY: bool = true;

    fn decode(ser: Serialization, bytes: &'a [u8]) -> Result<Self, MsgError> {
        let mut r = Reader::new(ser, bytes)?;
        Ok(MarkerArray {
            markers: r.seq("markers", MIN_MARKER, read_marker)?,
        })
    }

    fn encode(&self, ser: Serialization) -> Vec<u8> {
        let cap = 8 + self.markers.iter().map(marker_capacity).sum::<usize>();
        let mut w = Writer::new(ser, cap);
        w.seq(&self.markers, write_marker);
        w.buf
    }
}
