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
