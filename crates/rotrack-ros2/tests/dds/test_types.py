"""The declarations in ros2_types.py field for field against the ROS 2 Humble/Jazzy message
definitions (the field lines of the upstream .msg files: ros2/rcl_interfaces builtin_interfaces,
ros2/common_interfaces std_msgs / geometry_msgs / sensor_msgs / visualization_msgs,
ros2/geometry2 tf2_msgs, ros-perception/vision_msgs 4.x), and a CDR round trip of the types
the node publishes (those the sim's MCAP does not carry)."""

import math

import pytest

import ros2_types as rt
from msg_schema import declared_fields, norm_type

MSG_FIELDS = {
    "builtin_interfaces/msg/Time": "int32 sec; uint32 nanosec",
    "builtin_interfaces/msg/Duration": "int32 sec; uint32 nanosec",
    "std_msgs/msg/Header": "builtin_interfaces/Time stamp; string frame_id",
    "std_msgs/msg/ColorRGBA": "float32 r; float32 g; float32 b; float32 a",
    "std_msgs/msg/String": "string data",
    "geometry_msgs/msg/Point": "float64 x; float64 y; float64 z",
    "geometry_msgs/msg/Quaternion": "float64 x; float64 y; float64 z; float64 w",
    "geometry_msgs/msg/Vector3": "float64 x; float64 y; float64 z",
    "geometry_msgs/msg/Pose": "Point position; Quaternion orientation",
    "geometry_msgs/msg/PoseWithCovariance": "Pose pose; float64[36] covariance",
    "geometry_msgs/msg/Transform": "Vector3 translation; Quaternion rotation",
    "geometry_msgs/msg/TransformStamped":
        "std_msgs/Header header; string child_frame_id; Transform transform",
    "tf2_msgs/msg/TFMessage": "geometry_msgs/TransformStamped[] transforms",
    "sensor_msgs/msg/Image": "std_msgs/Header header; uint32 height; uint32 width; "
                             "string encoding; uint8 is_bigendian; uint32 step; uint8[] data",
    "sensor_msgs/msg/CompressedImage": "std_msgs/Header header; string format; uint8[] data",
    "sensor_msgs/msg/RegionOfInterest":
        "uint32 x_offset; uint32 y_offset; uint32 height; uint32 width; bool do_rectify",
    "sensor_msgs/msg/CameraInfo":
        "std_msgs/Header header; uint32 height; uint32 width; string distortion_model; "
        "float64[] d; float64[9] k; float64[9] r; float64[12] p; uint32 binning_x; "
        "uint32 binning_y; RegionOfInterest roi",
    "sensor_msgs/msg/Imu":
        "std_msgs/Header header; geometry_msgs/Quaternion orientation; "
        "float64[9] orientation_covariance; geometry_msgs/Vector3 angular_velocity; "
        "float64[9] angular_velocity_covariance; geometry_msgs/Vector3 linear_acceleration; "
        "float64[9] linear_acceleration_covariance",
    "vision_msgs/msg/Point2D": "float64 x; float64 y",
    "vision_msgs/msg/Pose2D": "vision_msgs/Point2D position; float64 theta",
    "vision_msgs/msg/BoundingBox2D": "vision_msgs/Pose2D center; float64 size_x; float64 size_y",
    "vision_msgs/msg/BoundingBox3D": "geometry_msgs/Pose center; geometry_msgs/Vector3 size",
    "vision_msgs/msg/ObjectHypothesis": "string class_id; float64 score",
    "vision_msgs/msg/ObjectHypothesisWithPose":
        "ObjectHypothesis hypothesis; geometry_msgs/PoseWithCovariance pose",
    "vision_msgs/msg/Detection2D": "std_msgs/Header header; ObjectHypothesisWithPose[] results; "
                                   "BoundingBox2D bbox; string id",
    "vision_msgs/msg/Detection2DArray": "std_msgs/Header header; Detection2D[] detections",
    "vision_msgs/msg/Detection3D": "std_msgs/Header header; ObjectHypothesisWithPose[] results; "
                                   "BoundingBox3D bbox; string id",
    "vision_msgs/msg/Detection3DArray": "std_msgs/Header header; Detection3D[] detections",
    "visualization_msgs/msg/UVCoordinate": "float32 u; float32 v",
    "visualization_msgs/msg/MeshFile": "string filename; uint8[] data",
    "visualization_msgs/msg/Marker":
        "std_msgs/Header header; string ns; int32 id; int32 type; int32 action; "
        "geometry_msgs/Pose pose; geometry_msgs/Vector3 scale; std_msgs/ColorRGBA color; "
        "builtin_interfaces/Duration lifetime; bool frame_locked; geometry_msgs/Point[] points; "
        "std_msgs/ColorRGBA[] colors; string texture_resource; "
        "sensor_msgs/CompressedImage texture; UVCoordinate[] uv_coordinates; string text; "
        "string mesh_resource; MeshFile mesh_file; bool mesh_use_embedded_materials",
    "visualization_msgs/msg/MarkerArray": "Marker[] markers",
}


def test_every_type_is_checked():
    assert set(MSG_FIELDS) == set(rt.ROS_TYPES)


@pytest.mark.parametrize("ros_type", sorted(MSG_FIELDS))
def test_declaration_matches_the_msg_file(ros_type):
    pkg = ros_type.split("/")[0]
    expected = [(norm_type(t, pkg), n) for t, n in
                (f.split() for f in MSG_FIELDS[ros_type].split("; "))]
    cls = rt.ROS_TYPES[ros_type]
    assert declared_fields(cls) == expected
    name = ros_type.split("/")
    assert cls.__idl_typename__ == f"{name[0]}::msg::dds_::{name[2]}_"


def _sample_marker(i):
    return rt.Marker_(
        header=rt.Header_(stamp=rt.Time_(sec=1700000000, nanosec=33_333_333), frame_id="cam"),
        ns="rotrack", id=i, type=rt.MARKER_SPHERE, action=rt.MARKER_ADD,
        pose=rt.Pose_(position=rt.Point_(x=0.5, y=-0.25, z=4.0)),
        scale=rt.Vector3_(x=0.2, y=0.2, z=0.2),
        color=rt.ColorRGBA_(r=1.0, g=0.5, b=0.0, a=1.0),
        lifetime=rt.Duration_(sec=0, nanosec=100_000_000), frame_locked=True,
        points=[rt.Point_(x=1.0, y=2.0, z=3.0)], colors=[rt.ColorRGBA_(r=0.25)],
        texture_resource="embedded://t",
        texture=rt.CompressedImage_(format="png", data=[1, 2, 3]),
        uv_coordinates=[rt.UVCoordinate_(u=0.5, v=0.75)], text=str(i),
        mesh_resource="", mesh_file=rt.MeshFile_(filename="m.dae", data=[9] * 5),
        mesh_use_embedded_materials=True,
    )


def test_output_types_round_trip():
    nan = float("nan")
    tracks = rt.Detection2DArray_(
        header=rt.Header_(stamp=rt.Time_(sec=1, nanosec=2), frame_id="camera_color_optical_frame"),
        detections=[rt.Detection2D_(
            results=[rt.ObjectHypothesisWithPose_(
                hypothesis=rt.ObjectHypothesis_(class_id="0", score=0.9),
                pose=rt.PoseWithCovariance_(pose=rt.Pose_(position=rt.Point_(x=nan, y=nan, z=nan))))],
            bbox=rt.BoundingBox2D_(center=rt.Pose2D_(position=rt.Point2D_(x=10.5, y=20.25)),
                                   size_x=4.0, size_y=8.0),
            id="17")],
    )
    back = rt.Detection2DArray_.deserialize(tracks.serialize())
    p = back.detections[0].results[0].pose.pose.position
    assert all(math.isnan(v) for v in (p.x, p.y, p.z))
    assert back.detections[0].id == "17" and back.detections[0].bbox.size_y == 8.0
    points = rt.Detection3DArray_(detections=[rt.Detection3D_(
        bbox=rt.BoundingBox3D_(center=rt.Pose_(position=rt.Point_(x=1, y=2, z=3)),
                               size=rt.Vector3_(x=0.5, y=1.7, z=0.3)), id="3")])
    assert rt.Detection3DArray_.deserialize(points.serialize()) == points
    markers = rt.MarkerArray_(markers=[rt.Marker_(action=rt.MARKER_DELETEALL)]
                              + [_sample_marker(i) for i in range(3)])
    data = markers.serialize()
    assert data[:4] == b"\x00\x01\x00\x00"  # plain CDR, little-endian
    assert rt.MarkerArray_.deserialize(data) == markers
