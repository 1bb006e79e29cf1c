//! How each message type decodes and encodes ([`RosMessage`] for every struct of `types`).

use crate::container::Serialization;
use crate::msgs::types::*;
use crate::msgs::wire::{wire_len, Reader, Writer};

/// Reads only the header stamp (nanoseconds) of a message that starts with a `std_msgs/Header`,
/// without decoding the rest (cheap for images).
pub fn header_stamp_ns(ser: Serialization, bytes: &[u8]) -> Result<i64, MsgError> {
    let mut r = Reader::new(ser, bytes)?;
    if !r.cdr {
        r.u32("header.seq")?;
    }
    r.time("header.stamp")
}

impl<'a> RosMessage<'a> for Image<'a> {
    const ROS2_TYPE: &'static str = "sensor_msgs/msg/Image";
    const ROS1_TYPE: &'static str = "sensor_msgs/Image";
    const ROS1_MD5: &'static str = "060021388200f6f0f447d0fcd9c64743";
    const ROS2_DEFINITION: &'static str =
        concat!("std_msgs/Header header\n", image_fields!(), ros2_header!());
    const ROS1_DEFINITION: &'static str =
        concat!("Header header\n", image_fields!(), ros1_header!());

    fn decode(ser: Serialization, bytes: &'a [u8]) -> Result<Self, MsgError> {
        let mut r = Reader::new(ser, bytes)?;
        Ok(Image {
            header: r.header()?,
            height: r.u32("height")?,
            width: r.u32("width")?,
            encoding: r.string("encoding")?,
            is_bigendian: r.bool("is_bigendian")?,
            step: r.u32("step")?,
            data: r.bytes("data")?,
        })
    }

    fn encode(&self, ser: Serialization) -> Vec<u8> {
        let mut w = Writer::new(ser, 64 + self.data.len());
        w.header(&self.header);
        w.u32(self.height);
        w.u32(self.width);
        w.string(&self.encoding);
        w.bool(self.is_bigendian);
        w.u32(self.step);
        w.bytes(self.data);
        w.buf
    }
}

impl<'a> RosMessage<'a> for CompressedImage<'a> {
    const ROS2_TYPE: &'static str = "sensor_msgs/msg/CompressedImage";
    const ROS1_TYPE: &'static str = "sensor_msgs/CompressedImage";
    const ROS1_MD5: &'static str = "8f7a12909da2c9d3332d540a0977563f";
    const ROS2_DEFINITION: &'static str = concat!(
        "std_msgs/Header header\n",
        "string format\n",
        "uint8[] data\n",
        ros2_header!()
    );
    const ROS1_DEFINITION: &'static str = concat!(
        "Header header\n",
        "string format\n",
        "uint8[] data\n",
        ros1_header!()
    );

    fn decode(ser: Serialization, bytes: &'a [u8]) -> Result<Self, MsgError> {
        let mut r = Reader::new(ser, bytes)?;
        Ok(CompressedImage {
            header: r.header()?,
            format: r.string("format")?,
            data: r.bytes("data")?,
        })
    }

    fn encode(&self, ser: Serialization) -> Vec<u8> {
        let mut w = Writer::new(ser, 64 + self.data.len());
        w.header(&self.header);
        w.string(&self.format);
        w.bytes(self.data);
        w.buf
    }
}

impl<'a> RosMessage<'a> for CameraInfo {
    const ROS2_TYPE: &'static str = "sensor_msgs/msg/CameraInfo";
    const ROS1_TYPE: &'static str = "sensor_msgs/CameraInfo";
    const ROS1_MD5: &'static str = "c9a58c1b0b154e0e6da7578cb991d214";
    const ROS2_DEFINITION: &'static str = concat!(
        "std_msgs/Header header\n",
        camera_info_fields!("d", "k", "r", "p", "RegionOfInterest"),
        ros2_header!(),
        roi_nested!()
    );
    const ROS1_DEFINITION: &'static str = concat!(
        "Header header\n",
        camera_info_fields!("D", "K", "R", "P", "RegionOfInterest"),
        ros1_header!(),
        roi_nested!()
    );

    fn decode(ser: Serialization, bytes: &'a [u8]) -> Result<Self, MsgError> {
        let mut r = Reader::new(ser, bytes)?;
        Ok(CameraInfo {
            header: r.header()?,
            height: r.u32("height")?,
            width: r.u32("width")?,
            distortion_model: r.string("distortion_model")?,
            d: r.f64_seq("d")?,
            k: r.f64_array("k")?,
            r: r.f64_array("r")?,
            p: r.f64_array("p")?,
            binning_x: r.u32("binning_x")?,
            binning_y: r.u32("binning_y")?,
            roi: RegionOfInterest {
                x_offset: r.u32("roi.x_offset")?,
                y_offset: r.u32("roi.y_offset")?,
                height: r.u32("roi.height")?,
                width: r.u32("roi.width")?,
                do_rectify: r.bool("roi.do_rectify")?,
            },
        })
    }

    fn encode(&self, ser: Serialization) -> Vec<u8> {
        let mut w = Writer::new(ser, 400 + 8 * self.d.len());
        w.header(&self.header);
        w.u32(self.height);
        w.u32(self.width);
        w.string(&self.distortion_model);
        w.f64_seq(&self.d);
        w.f64s(&self.k);
        w.f64s(&self.r);
        w.f64s(&self.p);
        w.u32(self.binning_x);
        w.u32(self.binning_y);
        w.u32(self.roi.x_offset);
        w.u32(self.roi.y_offset);
        w.u32(self.roi.height);
        w.u32(self.roi.width);
        w.bool(self.roi.do_rectify);
        w.buf
    }
}

impl<'a> RosMessage<'a> for Imu {
    const ROS2_TYPE: &'static str = "sensor_msgs/msg/Imu";
    const ROS1_TYPE: &'static str = "sensor_msgs/Imu";
    const ROS1_MD5: &'static str = "6a62c6daae103f4ff57a132d6f95cec2";
    const ROS2_DEFINITION: &'static str = concat!(
        "std_msgs/Header header\n",
        imu_fields!("geometry_msgs/Quaternion", "geometry_msgs/Vector3"),
        ros2_header!(),
        quaternion!(),
        vector3!()
    );
    const ROS1_DEFINITION: &'static str = concat!(
        "Header header\n",
        imu_fields!("geometry_msgs/Quaternion", "geometry_msgs/Vector3"),
        ros1_header!(),
        quaternion!(),
        vector3!()
    );

    fn decode(ser: Serialization, bytes: &'a [u8]) -> Result<Self, MsgError> {
        let mut r = Reader::new(ser, bytes)?;
        Ok(Imu {
            header: r.header()?,
            orientation: r.quaternion("orientation")?,
            orientation_covariance: r.f64_array("orientation_covariance")?,
            angular_velocity: r.vector3("angular_velocity")?,
            angular_velocity_covariance: r.f64_array("angular_velocity_covariance")?,
            linear_acceleration: r.vector3("linear_acceleration")?,
            linear_acceleration_covariance: r.f64_array("linear_acceleration_covariance")?,
        })
    }

    fn encode(&self, ser: Serialization) -> Vec<u8> {
        let mut w = Writer::new(ser, 360);
        w.header(&self.header);
        w.f64s(&self.orientation);
        w.f64s(&self.orientation_covariance);
        w.f64s(&self.angular_velocity);
        w.f64s(&self.angular_velocity_covariance);
        w.f64s(&self.linear_acceleration);
        w.f64s(&self.linear_acceleration_covariance);
        w.buf
    }
}

impl<'a> RosMessage<'a> for Transform {
    const ROS2_TYPE: &'static str = "geometry_msgs/msg/Transform";
    const ROS1_TYPE: &'static str = "geometry_msgs/Transform";
    const ROS1_MD5: &'static str = "ac9eff44abf714214112b05d54a3cf9b";
    const ROS2_DEFINITION: &'static str = concat!(transform_def!(), vector3!(), quaternion!());
    const ROS1_DEFINITION: &'static str = concat!(transform_def!(), vector3!(), quaternion!());

    fn decode(ser: Serialization, bytes: &'a [u8]) -> Result<Self, MsgError> {
        Reader::new(ser, bytes)?.transform()
    }

    fn encode(&self, ser: Serialization) -> Vec<u8> {
        let mut w = Writer::new(ser, 56);
        w.transform(self);
        w.buf
    }
}

impl<'a> RosMessage<'a> for TransformStamped {
    const ROS2_TYPE: &'static str = "geometry_msgs/msg/TransformStamped";
    const ROS1_TYPE: &'static str = "geometry_msgs/TransformStamped";
    const ROS1_MD5: &'static str = "b5764a33bfeb3588febc2682852579b0";
    const ROS2_DEFINITION: &'static str = ros2_transform_stamped_def!();
    const ROS1_DEFINITION: &'static str = ros1_transform_stamped_def!();

    fn decode(ser: Serialization, bytes: &'a [u8]) -> Result<Self, MsgError> {
        Reader::new(ser, bytes)?.transform_stamped()
    }

    fn encode(&self, ser: Serialization) -> Vec<u8> {
        let mut w = Writer::new(ser, 128);
        w.transform_stamped(self);
        w.buf
    }
}

/// The fewest bytes one `TransformStamped` can take in either serialisation (two empty strings).
const MIN_TRANSFORM_STAMPED: usize = 8 + 4 + 4 + 7 * 8;

impl<'a> RosMessage<'a> for TfMessage {
    const ROS2_TYPE: &'static str = "tf2_msgs/msg/TFMessage";
    const ROS1_TYPE: &'static str = "tf2_msgs/TFMessage";
    const ROS1_MD5: &'static str = "94810edda583a504dfda3829e70d7eec";
    const ROS2_DEFINITION: &'static str = concat!(
        "geometry_msgs/TransformStamped[] transforms\n",
        sep!(),
        "MSG: geometry_msgs/TransformStamped\n",
        ros2_transform_stamped_def!()
    );
    const ROS1_DEFINITION: &'static str = concat!(
        "geometry_msgs/TransformStamped[] transforms\n",
        sep!(),
        "MSG: geometry_msgs/TransformStamped\n",
        ros1_transform_stamped_def!()
    );

    fn decode(ser: Serialization, bytes: &'a [u8]) -> Result<Self, MsgError> {
        let mut r = Reader::new(ser, bytes)?;
        let n = r.count("transforms", MIN_TRANSFORM_STAMPED)?;
        let mut transforms = Vec::with_capacity(n);
        for _ in 0..n {
            transforms.push(r.transform_stamped()?);
        }
        Ok(TfMessage { transforms })
    }

    fn encode(&self, ser: Serialization) -> Vec<u8> {
        let mut w = Writer::new(ser, 8 + 128 * self.transforms.len());
        w.u32(wire_len(self.transforms.len()));
        for t in &self.transforms {
            w.transform_stamped(t);
        }
        w.buf
    }
}

impl<'a> RosMessage<'a> for Float32 {
    const ROS2_TYPE: &'static str = "std_msgs/msg/Float32";
    const ROS1_TYPE: &'static str = "std_msgs/Float32";
    const ROS1_MD5: &'static str = "73fcbf46b49191e672908e50842a83d4";
    const ROS2_DEFINITION: &'static str = "float32 data\n";
    const ROS1_DEFINITION: &'static str = "float32 data\n";

    fn decode(ser: Serialization, bytes: &'a [u8]) -> Result<Self, MsgError> {
        let mut r = Reader::new(ser, bytes)?;
        Ok(Float32 {
            data: r.f32("data")?,
        })
    }

    fn encode(&self, ser: Serialization) -> Vec<u8> {
        let mut w = Writer::new(ser, 4);
        w.f32(self.data);
        w.buf
    }
}
