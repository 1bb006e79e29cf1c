"""ROS 2 message types as Cyclone DDS (cyclonedds-python) IDL structs.

Each class mirrors one ROS 2 Humble/Jazzy `.msg` file field for field, in order (checked against
ros2/common_interfaces, ros2/rcl_interfaces, ros2/geometry2 and ros-perception/vision_msgs 4.x),
with the DDS type name ROS 2's rmw layers give it: `<pkg>::msg::dds_::<Name>_`. All are @final
(plain CDR, XCDR1 on the wire, as rmw_fastrtps / rmw_cyclonedds / RustDDS-based nodes write them).

Constants of a .msg (Marker.SPHERE, ...) are not on the wire; the ones the tests need are module
constants here. `ROS_TYPES` maps the ROS type string an MCAP channel's schema names
("sensor_msgs/msg/Image") to its class.
"""

from dataclasses import dataclass, field

from cyclonedds.idl import IdlStruct
from cyclonedds.idl.annotations import final
from cyclonedds.idl.types import array, float32, float64, int32, sequence, uint8, uint32


# --- builtin_interfaces ---------------------------------------------------------------------


@final
@dataclass
class Time_(IdlStruct, typename="builtin_interfaces::msg::dds_::Time_"):
    sec: int32 = 0
    nanosec: uint32 = 0


@final
@dataclass
class Duration_(IdlStruct, typename="builtin_interfaces::msg::dds_::Duration_"):
    sec: int32 = 0
    nanosec: uint32 = 0


# --- std_msgs -------------------------------------------------------------------------------


@final
@dataclass
class Header_(IdlStruct, typename="std_msgs::msg::dds_::Header_"):
    stamp: Time_ = field(default_factory=Time_)
    frame_id: str = ""


@final
@dataclass
class ColorRGBA_(IdlStruct, typename="std_msgs::msg::dds_::ColorRGBA_"):
    r: float32 = 0.0
    g: float32 = 0.0
    b: float32 = 0.0
    a: float32 = 0.0


@final
@dataclass
class String_(IdlStruct, typename="std_msgs::msg::dds_::String_"):
    data: str = ""


# --- geometry_msgs --------------------------------------------------------------------------


@final
@dataclass
class Point_(IdlStruct, typename="geometry_msgs::msg::dds_::Point_"):
    x: float64 = 0.0
    y: float64 = 0.0
    z: float64 = 0.0


@final
@dataclass
class Quaternion_(IdlStruct, typename="geometry_msgs::msg::dds_::Quaternion_"):
    x: float64 = 0.0
    y: float64 = 0.0
    z: float64 = 0.0
    w: float64 = 1.0


@final
@dataclass
class Vector3_(IdlStruct, typename="geometry_msgs::msg::dds_::Vector3_"):
    x: float64 = 0.0
    y: float64 = 0.0
    z: float64 = 0.0


@final
@dataclass
class Pose_(IdlStruct, typename="geometry_msgs::msg::dds_::Pose_"):
    position: Point_ = field(default_factory=Point_)
    orientation: Quaternion_ = field(default_factory=Quaternion_)


@final
@dataclass
class PoseWithCovariance_(IdlStruct, typename="geometry_msgs::msg::dds_::PoseWithCovariance_"):
    pose: Pose_ = field(default_factory=Pose_)
    covariance: array[float64, 36] = field(default_factory=lambda: [0.0] * 36)


@final
@dataclass
class Transform_(IdlStruct, typename="geometry_msgs::msg::dds_::Transform_"):
    translation: Vector3_ = field(default_factory=Vector3_)
    rotation: Quaternion_ = field(default_factory=Quaternion_)


@final
@dataclass
class TransformStamped_(IdlStruct, typename="geometry_msgs::msg::dds_::TransformStamped_"):
    header: Header_ = field(default_factory=Header_)
    child_frame_id: str = ""
    transform: Transform_ = field(default_factory=Transform_)


# --- tf2_msgs -------------------------------------------------------------------------------


@final
@dataclass
class TFMessage_(IdlStruct, typename="tf2_msgs::msg::dds_::TFMessage_"):
    transforms: sequence[TransformStamped_] = field(default_factory=list)


# --- sensor_msgs ----------------------------------------------------------------------------


@final
@dataclass
class Image_(IdlStruct, typename="sensor_msgs::msg::dds_::Image_"):
    header: Header_ = field(default_factory=Header_)
    height: uint32 = 0
    width: uint32 = 0
    encoding: str = ""
    is_bigendian: uint8 = 0
    step: uint32 = 0
    data: sequence[uint8] = field(default_factory=list)


@final
@dataclass
class CompressedImage_(IdlStruct, typename="sensor_msgs::msg::dds_::CompressedImage_"):
    header: Header_ = field(default_factory=Header_)
    format: str = ""
    data: sequence[uint8] = field(default_factory=list)


@final
@dataclass
class RegionOfInterest_(IdlStruct, typename="sensor_msgs::msg::dds_::RegionOfInterest_"):
    x_offset: uint32 = 0
    y_offset: uint32 = 0
    height: uint32 = 0
    width: uint32 = 0
    do_rectify: bool = False


@final
@dataclass
class CameraInfo_(IdlStruct, typename="sensor_msgs::msg::dds_::CameraInfo_"):
    header: Header_ = field(default_factory=Header_)
    height: uint32 = 0
    width: uint32 = 0
    distortion_model: str = ""
    d: sequence[float64] = field(default_factory=list)
    k: array[float64, 9] = field(default_factory=lambda: [0.0] * 9)
    r: array[float64, 9] = field(default_factory=lambda: [0.0] * 9)
    p: array[float64, 12] = field(default_factory=lambda: [0.0] * 12)
    binning_x: uint32 = 0
    binning_y: uint32 = 0
    roi: RegionOfInterest_ = field(default_factory=RegionOfInterest_)


@final
@dataclass
class Imu_(IdlStruct, typename="sensor_msgs::msg::dds_::Imu_"):
    header: Header_ = field(default_factory=Header_)
    orientation: Quaternion_ = field(default_factory=Quaternion_)
    orientation_covariance: array[float64, 9] = field(default_factory=lambda: [0.0] * 9)
    angular_velocity: Vector3_ = field(default_factory=Vector3_)
    angular_velocity_covariance: array[float64, 9] = field(default_factory=lambda: [0.0] * 9)
    linear_acceleration: Vector3_ = field(default_factory=Vector3_)
    linear_acceleration_covariance: array[float64, 9] = field(default_factory=lambda: [0.0] * 9)


# --- vision_msgs (4.x) ----------------------------------------------------------------------


@final
@dataclass
class Point2D_(IdlStruct, typename="vision_msgs::msg::dds_::Point2D_"):
    x: float64 = 0.0
    y: float64 = 0.0


@final
@dataclass
class Pose2D_(IdlStruct, typename="vision_msgs::msg::dds_::Pose2D_"):
    position: Point2D_ = field(default_factory=Point2D_)
    theta: float64 = 0.0


@final
@dataclass
class BoundingBox2D_(IdlStruct, typename="vision_msgs::msg::dds_::BoundingBox2D_"):
    center: Pose2D_ = field(default_factory=Pose2D_)
    size_x: float64 = 0.0
    size_y: float64 = 0.0


@final
@dataclass
class BoundingBox3D_(IdlStruct, typename="vision_msgs::msg::dds_::BoundingBox3D_"):
    center: Pose_ = field(default_factory=Pose_)
    size: Vector3_ = field(default_factory=Vector3_)


@final
@dataclass
class ObjectHypothesis_(IdlStruct, typename="vision_msgs::msg::dds_::ObjectHypothesis_"):
    class_id: str = ""
    score: float64 = 0.0


@final
@dataclass
class ObjectHypothesisWithPose_(
    IdlStruct, typename="vision_msgs::msg::dds_::ObjectHypothesisWithPose_"
):
    hypothesis: ObjectHypothesis_ = field(default_factory=ObjectHypothesis_)
    pose: PoseWithCovariance_ = field(default_factory=PoseWithCovariance_)


@final
@dataclass
class Detection2D_(IdlStruct, typename="vision_msgs::msg::dds_::Detection2D_"):
    header: Header_ = field(default_factory=Header_)
    results: sequence[ObjectHypothesisWithPose_] = field(default_factory=list)
    bbox: BoundingBox2D_ = field(default_factory=BoundingBox2D_)
    id: str = ""


@final
@dataclass
class Detection2DArray_(IdlStruct, typename="vision_msgs::msg::dds_::Detection2DArray_"):
    header: Header_ = field(default_factory=Header_)
    detections: sequence[Detection2D_] = field(default_factory=list)


@final
@dataclass
class Detection3D_(IdlStruct, typename="vision_msgs::msg::dds_::Detection3D_"):
    header: Header_ = field(default_factory=Header_)
    results: sequence[ObjectHypothesisWithPose_] = field(default_factory=list)
    bbox: BoundingBox3D_ = field(default_factory=BoundingBox3D_)
    id: str = ""


@final
@dataclass
class Detection3DArray_(IdlStruct, typename="vision_msgs::msg::dds_::Detection3DArray_"):
    header: Header_ = field(default_factory=Header_)
    detections: sequence[Detection3D_] = field(default_factory=list)


# --- visualization_msgs ---------------------------------------------------------------------

MARKER_SPHERE = 2
MARKER_TEXT_VIEW_FACING = 9
MARKER_ADD = 0
MARKER_DELETE = 2
MARKER_DELETEALL = 3


@final
@dataclass
class UVCoordinate_(IdlStruct, typename="visualization_msgs::msg::dds_::UVCoordinate_"):
    u: float32 = 0.0
    v: float32 = 0.0


@final
@dataclass
class MeshFile_(IdlStruct, typename="visualization_msgs::msg::dds_::MeshFile_"):
    filename: str = ""
    data: sequence[uint8] = field(default_factory=list)


@final
@dataclass
class Marker_(IdlStruct, typename="visualization_msgs::msg::dds_::Marker_"):
    header: Header_ = field(default_factory=Header_)
    ns: str = ""
    id: int32 = 0
    type: int32 = 0
    action: int32 = 0
    pose: Pose_ = field(default_factory=Pose_)
    scale: Vector3_ = field(default_factory=Vector3_)
    color: ColorRGBA_ = field(default_factory=ColorRGBA_)
    lifetime: Duration_ = field(default_factory=Duration_)
    frame_locked: bool = False
    points: sequence[Point_] = field(default_factory=list)
    colors: sequence[ColorRGBA_] = field(default_factory=list)
    texture_resource: str = ""
    texture: CompressedImage_ = field(default_factory=CompressedImage_)
    uv_coordinates: sequence[UVCoordinate_] = field(default_factory=list)
    text: str = ""
    mesh_resource: str = ""
    mesh_file: MeshFile_ = field(default_factory=MeshFile_)
    mesh_use_embedded_materials: bool = False


@final
@dataclass
class MarkerArray_(IdlStruct, typename="visualization_msgs::msg::dds_::MarkerArray_"):
    markers: sequence[Marker_] = field(default_factory=list)


# --- lookup ---------------------------------------------------------------------------------

ROS_TYPES = {
    "builtin_interfaces/msg/Time": Time_,
    "builtin_interfaces/msg/Duration": Duration_,
    "std_msgs/msg/Header": Header_,
    "std_msgs/msg/ColorRGBA": ColorRGBA_,
    "std_msgs/msg/String": String_,
    "geometry_msgs/msg/Point": Point_,
    "geometry_msgs/msg/Quaternion": Quaternion_,
    "geometry_msgs/msg/Vector3": Vector3_,
    "geometry_msgs/msg/Pose": Pose_,
    "geometry_msgs/msg/PoseWithCovariance": PoseWithCovariance_,
    "geometry_msgs/msg/Transform": Transform_,
    "geometry_msgs/msg/TransformStamped": TransformStamped_,
    "tf2_msgs/msg/TFMessage": TFMessage_,
    "sensor_msgs/msg/Image": Image_,
    "sensor_msgs/msg/CompressedImage": CompressedImage_,
    "sensor_msgs/msg/RegionOfInterest": RegionOfInterest_,
    "sensor_msgs/msg/CameraInfo": CameraInfo_,
    "sensor_msgs/msg/Imu": Imu_,
    "vision_msgs/msg/Point2D": Point2D_,
    "vision_msgs/msg/Pose2D": Pose2D_,
    "vision_msgs/msg/BoundingBox2D": BoundingBox2D_,
    "vision_msgs/msg/BoundingBox3D": BoundingBox3D_,
    "vision_msgs/msg/ObjectHypothesis": ObjectHypothesis_,
    "vision_msgs/msg/ObjectHypothesisWithPose": ObjectHypothesisWithPose_,
    "vision_msgs/msg/Detection2D": Detection2D_,
    "vision_msgs/msg/Detection2DArray": Detection2DArray_,
    "vision_msgs/msg/Detection3D": Detection3D_,
    "vision_msgs/msg/Detection3DArray": Detection3DArray_,
    "visualization_msgs/msg/UVCoordinate": UVCoordinate_,
    "visualization_msgs/msg/MeshFile": MeshFile_,
    "visualization_msgs/msg/Marker": Marker_,
    "visualization_msgs/msg/MarkerArray": MarkerArray_,
}


def dds_topic(ros_topic: str) -> str:
    """The DDS topic name of a ROS 2 topic: `/camera/imu` -> `rt/camera/imu`."""
    return "rt/" + ros_topic.lstrip("/")


def stamp_ns(t: Time_) -> int:
    return int(t.sec) * 1_000_000_000 + int(t.nanosec)


def time_from_ns(ns: int) -> Time_:
    return Time_(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)
