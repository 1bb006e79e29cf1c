//! The message definitions as ROS 2 MCAP schemas and ROS 1 connection headers carry them.

// Definitions. Pieces are macros so that `concat!` can assemble the full texts at compile time.

macro_rules! sep {
    () => {
        "================================================================================\n"
    };
}

macro_rules! ros2_header {
    () => {
        concat!(
            sep!(),
            "MSG: std_msgs/Header\n",
            "builtin_interfaces/Time stamp\n",
            "string frame_id\n",
            sep!(),
            "MSG: builtin_interfaces/Time\n",
            "int32 sec\n",
            "uint32 nanosec\n"
        )
    };
}

macro_rules! ros1_header {
    () => {
        concat!(
            sep!(),
            "MSG: std_msgs/Header\n",
            "uint32 seq\n",
            "time stamp\n",
            "string frame_id\n"
        )
    };
}

macro_rules! vector3 {
    () => {
        concat!(
            sep!(),
            "MSG: geometry_msgs/Vector3\n",
            "float64 x\n",
            "float64 y\n",
            "float64 z\n"
        )
    };
}

macro_rules! quaternion {
    () => {
        concat!(
            sep!(),
            "MSG: geometry_msgs/Quaternion\n",
            "float64 x\n",
            "float64 y\n",
            "float64 z\n",
            "float64 w\n"
        )
    };
}

macro_rules! transform_def {
    () => {
        concat!(
            "geometry_msgs/Vector3 translation\n",
            "geometry_msgs/Quaternion rotation\n"
        )
    };
}

macro_rules! transform_nested {
    () => {
        concat!(
            sep!(),
            "MSG: geometry_msgs/Transform\n",
            transform_def!(),
            vector3!(),
            quaternion!()
        )
    };
}

macro_rules! ros2_transform_stamped_def {
    () => {
        concat!(
            "std_msgs/Header header\n",
            "string child_frame_id\n",
            "geometry_msgs/Transform transform\n",
            ros2_header!(),
            transform_nested!()
        )
    };
}

macro_rules! ros1_transform_stamped_def {
    () => {
        concat!(
            "Header header\n",
            "string child_frame_id\n",
            "Transform transform\n",
            ros1_header!(),
            transform_nested!()
        )
    };
}

macro_rules! image_fields {
    () => {
        concat!(
            "uint32 height\n",
            "uint32 width\n",
            "string encoding\n",
            "uint8 is_bigendian\n",
            "uint32 step\n",
            "uint8[] data\n"
        )
    };
}

macro_rules! camera_info_fields {
    ($d:literal, $k:literal, $r:literal, $p:literal, $roi:literal) => {
        concat!(
            "uint32 height\n",
            "uint32 width\n",
            "string distortion_model\n",
            "float64[] ",
            $d,
            "\nfloat64[9] ",
            $k,
            "\nfloat64[9] ",
            $r,
            "\nfloat64[12] ",
            $p,
            "\nuint32 binning_x\n",
            "uint32 binning_y\n",
            $roi,
            " roi\n"
        )
    };
}

macro_rules! roi_nested {
    () => {
        concat!(
            sep!(),
            "MSG: sensor_msgs/RegionOfInterest\n",
            "uint32 x_offset\n",
            "uint32 y_offset\n",
            "uint32 height\n",
            "uint32 width\n",
            "bool do_rectify\n"
        )
    };
}

macro_rules! imu_fields {
    ($q:literal, $v:literal) => {
        concat!(
            $q,
            " orientation\n",
            "float64[9] orientation_covariance\n",
            $v,
            " angular_velocity\n",
            "float64[9] angular_velocity_covariance\n",
            $v,
            " linear_acceleration\n",
            "float64[9] linear_acceleration_covariance\n"
        )
    };
}

// ROS 2 only (vision_msgs 4.x, visualization_msgs of Humble/Jazzy). Field types are written as the
// .msg files write them: relative within their own package, `pkg/Name` across packages.

macro_rules! point {
    () => {
        concat!(
            sep!(),
            "MSG: geometry_msgs/Point\n",
            "float64 x\n",
            "float64 y\n",
            "float64 z\n"
        )
    };
}

/// ROS 2's Quaternion.msg carries default values (the identity rotation).
macro_rules! ros2_quaternion {
    () => {
        concat!(
            sep!(),
            "MSG: geometry_msgs/Quaternion\n",
            "float64 x 0\n",
            "float64 y 0\n",
            "float64 z 0\n",
            "float64 w 1\n"
        )
    };
}

/// `geometry_msgs/Pose` and what it uses.
macro_rules! pose_nested {
    () => {
        concat!(
            sep!(),
            "MSG: geometry_msgs/Pose\n",
            "Point position\n",
            "Quaternion orientation\n",
            point!(),
            ros2_quaternion!()
        )
    };
}

/// `vision_msgs/ObjectHypothesisWithPose` and what it uses.
macro_rules! hypothesis_with_pose_nested {
    () => {
        concat!(
            sep!(),
            "MSG: vision_msgs/ObjectHypothesisWithPose\n",
            "ObjectHypothesis hypothesis\n",
            "geometry_msgs/PoseWithCovariance pose\n",
            sep!(),
            "MSG: vision_msgs/ObjectHypothesis\n",
            "string class_id\n",
            "float64 score\n",
            sep!(),
            "MSG: geometry_msgs/PoseWithCovariance\n",
            "Pose pose\n",
            "float64[36] covariance\n",
            pose_nested!()
        )
    };
}

/// The fields of `vision_msgs/Detection2D`.
macro_rules! detection2d_fields {
    () => {
        concat!(
            "std_msgs/Header header\n",
            "ObjectHypothesisWithPose[] results\n",
            "BoundingBox2D bbox\n",
            "string id\n"
        )
    };
}

/// What `vision_msgs/Detection2D` uses, but the header.
macro_rules! detection2d_deps {
    () => {
        concat!(
            hypothesis_with_pose_nested!(),
            sep!(),
            "MSG: vision_msgs/BoundingBox2D\n",
            "vision_msgs/Pose2D center\n",
            "float64 size_x\n",
            "float64 size_y\n",
            sep!(),
            "MSG: vision_msgs/Pose2D\n",
            "vision_msgs/Point2D position\n",
            "float64 theta\n",
            sep!(),
            "MSG: vision_msgs/Point2D\n",
            "float64 x\n",
            "float64 y\n"
        )
    };
}

/// The fields of `vision_msgs/Detection3D`.
macro_rules! detection3d_fields {
    () => {
        concat!(
            "std_msgs/Header header\n",
            "ObjectHypothesisWithPose[] results\n",
            "BoundingBox3D bbox\n",
            "string id\n"
        )
    };
}

/// What `vision_msgs/Detection3D` uses, but the header.
macro_rules! detection3d_deps {
    () => {
        concat!(
            hypothesis_with_pose_nested!(),
            sep!(),
            "MSG: vision_msgs/BoundingBox3D\n",
            "geometry_msgs/Pose center\n",
            "geometry_msgs/Vector3 size\n",
            vector3!()
        )
    };
}

/// The constants and fields of `visualization_msgs/Marker` (Jazzy; Humble lacks `ARROW_STRIP`).
macro_rules! marker_fields {
    () => {
        concat!(
            "int32 ARROW=0\n",
            "int32 CUBE=1\n",
            "int32 SPHERE=2\n",
            "int32 CYLINDER=3\n",
            "int32 LINE_STRIP=4\n",
            "int32 LINE_LIST=5\n",
            "int32 CUBE_LIST=6\n",
            "int32 SPHERE_LIST=7\n",
            "int32 POINTS=8\n",
            "int32 TEXT_VIEW_FACING=9\n",
            "int32 MESH_RESOURCE=10\n",
            "int32 TRIANGLE_LIST=11\n",
            "int32 ARROW_STRIP=12\n",
            "int32 ADD=0\n",
            "int32 MODIFY=0\n",
            "int32 DELETE=2\n",
            "int32 DELETEALL=3\n",
            "std_msgs/Header header\n",
            "string ns\n",
            "int32 id\n",
            "int32 type\n",
            "int32 action\n",
            "geometry_msgs/Pose pose\n",
            "geometry_msgs/Vector3 scale\n",
            "std_msgs/ColorRGBA color\n",
            "builtin_interfaces/Duration lifetime\n",
            "bool frame_locked\n",
            "geometry_msgs/Point[] points\n",
            "std_msgs/ColorRGBA[] colors\n",
            "string texture_resource\n",
            "sensor_msgs/CompressedImage texture\n",
            "UVCoordinate[] uv_coordinates\n",
            "string text\n",
            "string mesh_resource\n",
            "MeshFile mesh_file\n",
            "bool mesh_use_embedded_materials\n"
        )
    };
}

/// What `visualization_msgs/Marker` uses, but the header (and its time).
macro_rules! marker_deps {
    () => {
        concat!(
            pose_nested!(),
            vector3!(),
            sep!(),
            "MSG: std_msgs/ColorRGBA\n",
            "float32 r\n",
            "float32 g\n",
            "float32 b\n",
            "float32 a\n",
            sep!(),
            "MSG: builtin_interfaces/Duration\n",
            "int32 sec\n",
            "uint32 nanosec\n",
            sep!(),
            "MSG: sensor_msgs/CompressedImage\n",
            "std_msgs/Header header\n",
            "string format\n",
            "uint8[] data\n",
            sep!(),
            "MSG: visualization_msgs/UVCoordinate\n",
            "float32 u\n",
            "float32 v\n",
            sep!(),
            "MSG: visualization_msgs/MeshFile\n",
            "string filename\n",
            "uint8[] data\n"
        )
    };
}
