//! The ROS messages a tracker reads, decoded from ROS 2 CDR and ROS 1 serialisation (and encoded,
//! for writers and tests).
//!
//! One small reader and one writer do both serialisations. ROS 2 CDR starts with a 4-byte
//! encapsulation header (`00 01` little endian, `00 00` big endian, then two option bytes) and
//! aligns every primitive to its own size, counted from the end of that header; strings are a `u32`
//! length that includes the terminating NUL, the bytes, and the NUL. ROS 1 serialisation is little
//! endian and packed, and its strings carry no NUL. Sequences are a `u32` count and the elements,
//! fixed-size arrays just the elements. Decoding never panics: a field that runs past the end is
//! [`MsgError::Short`], invalid UTF-8 or an unknown encapsulation is [`MsgError::Invalid`], and
//! sequence counts are checked against the bytes left before anything is allocated. Bytes after the
//! last field (CDR writers often pad the message to 4 bytes) are ignored.

use super::Serialization;

/// Why a message did not decode.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum MsgError {
    /// The message ends inside a field.
    #[error("message ends inside `{field}` (needs {need} bytes at offset {offset}, has {have})")]
    Short {
        /// The field being read.
        field: &'static str,
        /// Byte offset of the field.
        offset: usize,
        /// Bytes it needs.
        need: usize,
        /// Bytes left.
        have: usize,
    },
    /// Anything else wrong with the bytes (bad encapsulation header, invalid UTF-8, an absurd length).
    #[error("{0}")]
    Invalid(String),
}

/// `std_msgs/Header`.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Header {
    /// ROS 1 only (0 in ROS 2).
    pub seq: u32,
    /// The stamp in nanoseconds since the epoch.
    pub stamp_ns: i64,
    /// The coordinate frame.
    pub frame_id: String,
}

/// `sensor_msgs/Image`.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Image<'a> {
    /// Header.
    pub header: Header,
    /// Rows.
    pub height: u32,
    /// Columns.
    pub width: u32,
    /// `rgb8`, `bgr8`, `mono8`, `16UC1`, `32FC1`, ...
    pub encoding: String,
    /// Byte order of multi-byte pixels.
    pub is_bigendian: bool,
    /// Bytes per row.
    pub step: u32,
    /// The pixels, `step * height` bytes.
    pub data: &'a [u8],
}

/// `sensor_msgs/CompressedImage`.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct CompressedImage<'a> {
    /// Header.
    pub header: Header,
    /// `jpeg`, `png`, or the image_transport form `rgb8; jpeg compressed bgr8`.
    pub format: String,
    /// The compressed bytes.
    pub data: &'a [u8],
}

/// `sensor_msgs/RegionOfInterest`.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct RegionOfInterest {
    /// Left column.
    pub x_offset: u32,
    /// Top row.
    pub y_offset: u32,
    /// Rows.
    pub height: u32,
    /// Columns.
    pub width: u32,
    /// Whether a rectified sub-window is meant.
    pub do_rectify: bool,
}

/// `sensor_msgs/CameraInfo` (ROS 1 field names `D K R P` are `d k r p` here, as in ROS 2).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct CameraInfo {
    /// Header.
    pub header: Header,
    /// Image rows.
    pub height: u32,
    /// Image columns.
    pub width: u32,
    /// `plumb_bob`, `rational_polynomial`, `equidistant`, ...
    pub distortion_model: String,
    /// Distortion coefficients.
    pub d: Vec<f64>,
    /// Row-major 3x3 intrinsics.
    pub k: [f64; 9],
    /// Rectification rotation.
    pub r: [f64; 9],
    /// Row-major 3x4 projection.
    pub p: [f64; 12],
    /// Horizontal binning.
    pub binning_x: u32,
    /// Vertical binning.
    pub binning_y: u32,
    /// Region of interest.
    pub roi: RegionOfInterest,
}

/// `sensor_msgs/Imu`.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Imu {
    /// Header.
    pub header: Header,
    /// Quaternion `x y z w`.
    pub orientation: [f64; 4],
    /// `[0] = -1` means no orientation.
    pub orientation_covariance: [f64; 9],
    /// rad/s.
    pub angular_velocity: [f64; 3],
    /// Covariance of the rate.
    pub angular_velocity_covariance: [f64; 9],
    /// m/s².
    pub linear_acceleration: [f64; 3],
    /// Covariance of the acceleration.
    pub linear_acceleration_covariance: [f64; 9],
}

/// `geometry_msgs/Transform`.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Transform {
    /// Metres.
    pub translation: [f64; 3],
    /// Quaternion `x y z w`.
    pub rotation: [f64; 4],
}

/// `geometry_msgs/TransformStamped`: the pose of `child_frame_id` in `header.frame_id`.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct TransformStamped {
    /// Header (its frame is the parent).
    pub header: Header,
    /// The child frame.
    pub child_frame_id: String,
    /// Child coordinates to parent coordinates.
    pub transform: Transform,
}

/// `tf2_msgs/TFMessage` (`tf/tfMessage` in ROS 1).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct TfMessage {
    /// The transforms.
    pub transforms: Vec<TransformStamped>,
}

/// `std_msgs/Float32` (the RealSense Viewer's option values, e.g. depth units).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Float32 {
    /// The value.
    pub data: f32,
}

/// A message type this module decodes and encodes.
pub trait RosMessage<'a>: Sized {
    /// The ROS 2 type name, e.g. `sensor_msgs/msg/Image`.
    const ROS2_TYPE: &'static str;
    /// The ROS 1 type name, e.g. `sensor_msgs/Image`.
    const ROS1_TYPE: &'static str;
    /// The ROS 1 MD5 sum of the definition (what bag connection headers carry).
    const ROS1_MD5: &'static str;
    /// The full message definition as ROS 2 tools write it into an MCAP schema (`ros2msg`).
    const ROS2_DEFINITION: &'static str;
    /// The full message definition as ROS 1 bags carry it in connection headers.
    const ROS1_DEFINITION: &'static str;
    /// Decodes one message.
    fn decode(ser: Serialization, bytes: &'a [u8]) -> Result<Self, MsgError>;
    /// Encodes one message.
    fn encode(&self, ser: Serialization) -> Vec<u8>;
}

/// Reads only the header stamp (nanoseconds) of a message that starts with a `std_msgs/Header`,
/// without decoding the rest (cheap for images).
pub fn header_stamp_ns(ser: Serialization, bytes: &[u8]) -> Result<i64, MsgError> {
    let mut r = Reader::new(ser, bytes)?;
    if !r.cdr {
        r.u32("header.seq")?;
    }
    r.time("header.stamp")
}

// ---------------------------------------------------------------------------------------------
// Reader and writer

const NS_PER_S: i64 = 1_000_000_000;

/// A cursor over one serialised message.
struct Reader<'a> {
    buf: &'a [u8],
    pos: usize,
    /// Where CDR alignment is counted from (the end of the encapsulation header).
    origin: usize,
    cdr: bool,
    big_endian: bool,
}

impl<'a> Reader<'a> {
    fn new(ser: Serialization, buf: &'a [u8]) -> Result<Self, MsgError> {
        match ser {
            Serialization::Ros1 => Ok(Reader {
                buf,
                pos: 0,
                origin: 0,
                cdr: false,
                big_endian: false,
            }),
            Serialization::Cdr => {
                if buf.len() < 4 {
                    return Err(MsgError::Short {
                        field: "CDR encapsulation header",
                        offset: 0,
                        need: 4,
                        have: buf.len(),
                    });
                }
                let big_endian = match (buf[0], buf[1]) {
                    (0x00, 0x01) => false,
                    (0x00, 0x00) => true,
                    (a, b) => {
                        return Err(MsgError::Invalid(format!(
                            "unsupported CDR encapsulation 0x{a:02x}{b:02x} (only plain CDR is \
                             read: 0x0001 little endian, 0x0000 big endian)"
                        )))
                    }
                };
                Ok(Reader {
                    buf,
                    pos: 4,
                    origin: 4,
                    cdr: true,
                    big_endian,
                })
            }
        }
    }

    /// Skips CDR padding so that the next primitive of `n` bytes is aligned; a no-op in ROS 1.
    fn align(&mut self, n: usize) {
        if self.cdr && n > 1 {
            let rel = self.pos - self.origin;
            let pad = (n - rel % n) % n;
            // Past the end: the next read reports the field as short.
            self.pos = (self.pos + pad).min(self.buf.len());
        }
    }

    fn left(&self) -> usize {
        self.buf.len() - self.pos
    }

    fn take(&mut self, n: usize, field: &'static str) -> Result<&'a [u8], MsgError> {
        let have = self.left();
        if n > have {
            return Err(MsgError::Short {
                field,
                offset: self.pos,
                need: n,
                have,
            });
        }
        let s = &self.buf[self.pos..self.pos + n];
        self.pos += n;
        Ok(s)
    }

    fn fixed<const N: usize>(&mut self, field: &'static str) -> Result<[u8; N], MsgError> {
        self.align(N);
        let mut out = [0u8; N];
        out.copy_from_slice(self.take(N, field)?);
        if self.big_endian {
            out.reverse();
        }
        Ok(out)
    }

    fn u8(&mut self, field: &'static str) -> Result<u8, MsgError> {
        Ok(self.take(1, field)?[0])
    }

    fn bool(&mut self, field: &'static str) -> Result<bool, MsgError> {
        Ok(self.u8(field)? != 0)
    }

    fn u32(&mut self, field: &'static str) -> Result<u32, MsgError> {
        Ok(u32::from_le_bytes(self.fixed(field)?))
    }

    fn i32(&mut self, field: &'static str) -> Result<i32, MsgError> {
        Ok(i32::from_le_bytes(self.fixed(field)?))
    }

    fn f32(&mut self, field: &'static str) -> Result<f32, MsgError> {
        Ok(f32::from_le_bytes(self.fixed(field)?))
    }

    fn f64(&mut self, field: &'static str) -> Result<f64, MsgError> {
        Ok(f64::from_le_bytes(self.fixed(field)?))
    }

    fn f64_array<const N: usize>(&mut self, field: &'static str) -> Result<[f64; N], MsgError> {
        let mut out = [0.0; N];
        for v in &mut out {
            *v = self.f64(field)?;
        }
        Ok(out)
    }

    /// A sequence count whose elements take at least `min_elem` bytes each, checked against the
    /// bytes left (so a corrupt count never drives an allocation).
    fn count(&mut self, field: &'static str, min_elem: usize) -> Result<usize, MsgError> {
        let n = self.u32(field)? as usize;
        let need = n.saturating_mul(min_elem);
        if need > self.left() {
            return Err(MsgError::Short {
                field,
                offset: self.pos,
                need,
                have: self.left(),
            });
        }
        Ok(n)
    }

    /// `uint8[]`, borrowed.
    fn bytes(&mut self, field: &'static str) -> Result<&'a [u8], MsgError> {
        let n = self.u32(field)? as usize;
        self.take(n, field)
    }

    /// `float64[]`.
    fn f64_seq(&mut self, field: &'static str) -> Result<Vec<f64>, MsgError> {
        let n = self.count(field, 8)?;
        let mut out = Vec::with_capacity(n);
        for _ in 0..n {
            out.push(self.f64(field)?);
        }
        Ok(out)
    }

    fn string(&mut self, field: &'static str) -> Result<String, MsgError> {
        let n = self.u32(field)? as usize;
        let mut bytes = self.take(n, field)?;
        if self.cdr {
            // The length counts the terminating NUL; tolerate a writer that sends 0 for "".
            match bytes.split_last() {
                None => {}
                Some((0, rest)) => bytes = rest,
                Some(_) => {
                    return Err(MsgError::Invalid(format!(
                        "string `{field}` is not NUL-terminated"
                    )))
                }
            }
        }
        match std::str::from_utf8(bytes) {
            Ok(s) => Ok(s.to_owned()),
            Err(e) => Err(MsgError::Invalid(format!(
                "string `{field}` is not UTF-8 ({e})"
            ))),
        }
    }

    /// `time` (ROS 1: u32 secs, u32 nsecs) or `builtin_interfaces/Time` (i32 sec, u32 nanosec).
    fn time(&mut self, field: &'static str) -> Result<i64, MsgError> {
        let sec = if self.cdr {
            i64::from(self.i32(field)?)
        } else {
            i64::from(self.u32(field)?)
        };
        let nsec = i64::from(self.u32(field)?);
        // |sec| < 2^32 and nsec < 2^32: no overflow.
        Ok(sec * NS_PER_S + nsec)
    }

    fn header(&mut self) -> Result<Header, MsgError> {
        let seq = if self.cdr { 0 } else { self.u32("header.seq")? };
        let stamp_ns = self.time("header.stamp")?;
        let frame_id = self.string("header.frame_id")?;
        Ok(Header {
            seq,
            stamp_ns,
            frame_id,
        })
    }

    fn vector3(&mut self, field: &'static str) -> Result<[f64; 3], MsgError> {
        self.f64_array(field)
    }

    fn quaternion(&mut self, field: &'static str) -> Result<[f64; 4], MsgError> {
        self.f64_array(field)
    }

    fn transform(&mut self) -> Result<Transform, MsgError> {
        Ok(Transform {
            translation: self.vector3("transform.translation")?,
            rotation: self.quaternion("transform.rotation")?,
        })
    }

    fn transform_stamped(&mut self) -> Result<TransformStamped, MsgError> {
        Ok(TransformStamped {
            header: self.header()?,
            child_frame_id: self.string("child_frame_id")?,
            transform: self.transform()?,
        })
    }
}

/// Lengths are `u32` on the wire; a longer field (over 4 GiB) cannot be represented.
fn wire_len(n: usize) -> u32 {
    u32::try_from(n).unwrap_or(u32::MAX)
}

/// The encoder matching [`Reader`] (always little endian).
struct Writer {
    buf: Vec<u8>,
    origin: usize,
    cdr: bool,
}

impl Writer {
    fn new(ser: Serialization, capacity: usize) -> Self {
        let mut buf = Vec::with_capacity(capacity + 8);
        let cdr = ser == Serialization::Cdr;
        if cdr {
            buf.extend_from_slice(&[0x00, 0x01, 0x00, 0x00]);
        }
        Writer {
            origin: buf.len(),
            buf,
            cdr,
        }
    }

    fn align(&mut self, n: usize) {
        if self.cdr && n > 1 {
            let rel = self.buf.len() - self.origin;
            let pad = (n - rel % n) % n;
            self.buf.resize(self.buf.len() + pad, 0);
        }
    }

    fn bool(&mut self, v: bool) {
        self.buf.push(u8::from(v));
    }

    fn u32(&mut self, v: u32) {
        self.align(4);
        self.buf.extend_from_slice(&v.to_le_bytes());
    }

    fn i32(&mut self, v: i32) {
        self.align(4);
        self.buf.extend_from_slice(&v.to_le_bytes());
    }

    fn f32(&mut self, v: f32) {
        self.align(4);
        self.buf.extend_from_slice(&v.to_le_bytes());
    }

    fn f64(&mut self, v: f64) {
        self.align(8);
        self.buf.extend_from_slice(&v.to_le_bytes());
    }

    fn f64s(&mut self, vs: &[f64]) {
        for &v in vs {
            self.f64(v);
        }
    }

    fn bytes(&mut self, b: &[u8]) {
        self.u32(wire_len(b.len()));
        self.buf.extend_from_slice(b);
    }

    fn f64_seq(&mut self, vs: &[f64]) {
        self.u32(wire_len(vs.len()));
        self.f64s(vs);
    }

    fn string(&mut self, s: &str) {
        if self.cdr {
            self.u32(wire_len(s.len() + 1));
            self.buf.extend_from_slice(s.as_bytes());
            self.buf.push(0);
        } else {
            self.bytes(s.as_bytes());
        }
    }

    /// Writes a stamp; one outside the representable range saturates (ROS 1 time cannot be
    /// negative or past 2106, ROS 2 seconds are `i32`).
    fn time(&mut self, stamp_ns: i64) {
        let sec = stamp_ns.div_euclid(NS_PER_S);
        let nsec = stamp_ns.rem_euclid(NS_PER_S) as u32;
        if self.cdr {
            match i32::try_from(sec) {
                Ok(s) => {
                    self.i32(s);
                    self.u32(nsec);
                }
                Err(_) if sec < 0 => {
                    self.i32(i32::MIN);
                    self.u32(0);
                }
                Err(_) => {
                    self.i32(i32::MAX);
                    self.u32(999_999_999);
                }
            }
        } else {
            match u32::try_from(sec) {
                Ok(s) => {
                    self.u32(s);
                    self.u32(nsec);
                }
                Err(_) if sec < 0 => {
                    self.u32(0);
                    self.u32(0);
                }
                Err(_) => {
                    self.u32(u32::MAX);
                    self.u32(999_999_999);
                }
            }
        }
    }

    fn header(&mut self, h: &Header) {
        if !self.cdr {
            self.u32(h.seq);
        }
        self.time(h.stamp_ns);
        self.string(&h.frame_id);
    }

    fn transform(&mut self, t: &Transform) {
        self.f64s(&t.translation);
        self.f64s(&t.rotation);
    }

    fn transform_stamped(&mut self, t: &TransformStamped) {
        self.header(&t.header);
        self.string(&t.child_frame_id);
        self.transform(&t.transform);
    }
}

// ---------------------------------------------------------------------------------------------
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

// ---------------------------------------------------------------------------------------------
// The messages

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

#[cfg(test)]
mod tests {
    use super::*;

    // Little helpers that write ONE primitive each, so the fixtures below spell out the layout
    // field by field from the .msg definitions (not through the encoder under test).
    fn u32le(v: &mut Vec<u8>, x: u32) {
        v.extend_from_slice(&x.to_le_bytes());
    }
    fn i32le(v: &mut Vec<u8>, x: i32) {
        v.extend_from_slice(&x.to_le_bytes());
    }
    fn f64le(v: &mut Vec<u8>, x: f64) {
        v.extend_from_slice(&x.to_le_bytes());
    }
    fn f64s(v: &mut Vec<u8>, xs: &[f64]) {
        for &x in xs {
            f64le(v, x);
        }
    }
    fn pad(v: &mut Vec<u8>, n: usize) {
        v.extend(std::iter::repeat_n(0u8, n));
    }
    const CDR_LE: [u8; 4] = [0x00, 0x01, 0x00, 0x00];

    fn seq(n: usize, start: f64) -> Vec<f64> {
        (0..n).map(|i| start + i as f64).collect()
    }

    fn sample_imu() -> Imu {
        Imu {
            header: Header {
                seq: 7,
                stamp_ns: 1_700_000_000_123_456_789,
                frame_id: "imu_link".into(),
            },
            orientation: [0.0, 0.0, 0.0, 1.0],
            orientation_covariance: [-1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
            angular_velocity: [0.1, -0.2, 0.3],
            angular_velocity_covariance: seq(9, 10.0).try_into().unwrap(),
            linear_acceleration: [0.0, -9.81, 0.5],
            linear_acceleration_covariance: seq(9, 20.0).try_into().unwrap(),
        }
    }

    fn imu_tail(v: &mut Vec<u8>) {
        f64s(v, &[0.0, 0.0, 0.0, 1.0]); // orientation x y z w
        f64s(v, &[-1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]); // orientation_covariance[9]
        f64s(v, &[0.1, -0.2, 0.3]); // angular_velocity x y z
        f64s(v, &seq(9, 10.0)); // angular_velocity_covariance[9]
        f64s(v, &[0.0, -9.81, 0.5]); // linear_acceleration x y z
        f64s(v, &seq(9, 20.0)); // linear_acceleration_covariance[9]
    }

    #[test]
    fn imu_cdr_matches_hand_layout() {
        let mut v = CDR_LE.to_vec(); // encapsulation: CDR little endian, options 0
        i32le(&mut v, 1_700_000_000); // [0..4) header.stamp.sec
        u32le(&mut v, 123_456_789); // [4..8) header.stamp.nanosec
        u32le(&mut v, 9); // [8..12) frame_id length, "imu_link" + NUL
        v.extend_from_slice(b"imu_link\0"); // [12..21)
        pad(&mut v, 3); // [21..24) padding: the next f64 is aligned to 8
        imu_tail(&mut v); // [24..320) 37 f64
        assert_eq!(v.len(), 4 + 24 + 37 * 8);
        let imu = Imu::decode(Serialization::Cdr, &v).unwrap();
        let mut want = sample_imu();
        want.header.seq = 0; // ROS 2 has no seq
        assert_eq!(imu, want);
        assert_eq!(want.encode(Serialization::Cdr), v);
        assert_eq!(
            header_stamp_ns(Serialization::Cdr, &v).unwrap(),
            1_700_000_000_123_456_789
        );
    }

    #[test]
    fn imu_ros1_matches_hand_layout() {
        let mut v = Vec::new();
        u32le(&mut v, 7); // header.seq
        u32le(&mut v, 1_700_000_000); // header.stamp.secs
        u32le(&mut v, 123_456_789); // header.stamp.nsecs
        u32le(&mut v, 8); // frame_id length, no NUL
        v.extend_from_slice(b"imu_link");
        imu_tail(&mut v); // 37 f64, packed
        assert_eq!(v.len(), 12 + 4 + 8 + 37 * 8);
        let imu = Imu::decode(Serialization::Ros1, &v).unwrap();
        assert_eq!(imu, sample_imu());
        assert_eq!(sample_imu().encode(Serialization::Ros1), v);
        assert_eq!(
            header_stamp_ns(Serialization::Ros1, &v).unwrap(),
            1_700_000_000_123_456_789
        );
    }

    const PIXELS: [u8; 6] = [1, 2, 3, 4, 5, 6];

    fn sample_image() -> Image<'static> {
        Image {
            header: Header {
                seq: 3,
                stamp_ns: 10 * NS_PER_S + 20,
                frame_id: "cam".into(),
            },
            height: 1,
            width: 2,
            encoding: "rgb8".into(),
            is_bigendian: false,
            step: 6,
            data: &PIXELS,
        }
    }

    #[test]
    fn image_cdr_matches_hand_layout() {
        let mut v = CDR_LE.to_vec(); // encapsulation
        i32le(&mut v, 10); // [0..4) stamp.sec
        u32le(&mut v, 20); // [4..8) stamp.nanosec
        u32le(&mut v, 4); // [8..12) frame_id length "cam" + NUL
        v.extend_from_slice(b"cam\0"); // [12..16)
        u32le(&mut v, 1); // [16..20) height
        u32le(&mut v, 2); // [20..24) width
        u32le(&mut v, 5); // [24..28) encoding length "rgb8" + NUL
        v.extend_from_slice(b"rgb8\0"); // [28..33)
        v.push(0); // [33] is_bigendian
        pad(&mut v, 2); // [34..36) align step to 4
        u32le(&mut v, 6); // [36..40) step
        u32le(&mut v, 6); // [40..44) data count
        v.extend_from_slice(&PIXELS); // [44..50) data
        let img = Image::decode(Serialization::Cdr, &v).unwrap();
        let mut want = sample_image();
        want.header.seq = 0;
        assert_eq!(img, want);
        assert_eq!(want.encode(Serialization::Cdr), v);
        // A trailing pad to 4 bytes (as CDR writers do) is ignored.
        let mut padded = v.clone();
        pad(&mut padded, 2);
        assert_eq!(Image::decode(Serialization::Cdr, &padded).unwrap(), want);
    }

    #[test]
    fn image_cdr_big_endian_is_read() {
        let mut v = vec![0x00, 0x00, 0x00, 0x00]; // encapsulation: CDR big endian
        v.extend_from_slice(&10i32.to_be_bytes()); // sec
        v.extend_from_slice(&20u32.to_be_bytes()); // nanosec
        v.extend_from_slice(&4u32.to_be_bytes()); // frame_id length
        v.extend_from_slice(b"cam\0");
        v.extend_from_slice(&1u32.to_be_bytes()); // height
        v.extend_from_slice(&2u32.to_be_bytes()); // width
        v.extend_from_slice(&5u32.to_be_bytes()); // encoding length
        v.extend_from_slice(b"rgb8\0");
        v.push(0); // is_bigendian
        pad(&mut v, 2);
        v.extend_from_slice(&6u32.to_be_bytes()); // step
        v.extend_from_slice(&6u32.to_be_bytes()); // data count
        v.extend_from_slice(&PIXELS);
        let img = Image::decode(Serialization::Cdr, &v).unwrap();
        assert_eq!(img.header.stamp_ns, 10 * NS_PER_S + 20);
        assert_eq!((img.width, img.step, img.data), (2, 6, &PIXELS[..]));
    }

    #[test]
    fn image_ros1_matches_hand_layout() {
        let mut v = Vec::new();
        u32le(&mut v, 3); // header.seq
        u32le(&mut v, 10); // stamp.secs
        u32le(&mut v, 20); // stamp.nsecs
        u32le(&mut v, 3); // frame_id length
        v.extend_from_slice(b"cam");
        u32le(&mut v, 1); // height
        u32le(&mut v, 2); // width
        u32le(&mut v, 4); // encoding length
        v.extend_from_slice(b"rgb8");
        v.push(0); // is_bigendian
        u32le(&mut v, 6); // step (no padding in ROS 1)
        u32le(&mut v, 6); // data count
        v.extend_from_slice(&PIXELS);
        assert_eq!(
            Image::decode(Serialization::Ros1, &v).unwrap(),
            sample_image()
        );
        assert_eq!(sample_image().encode(Serialization::Ros1), v);
        assert_eq!(
            header_stamp_ns(Serialization::Ros1, &v).unwrap(),
            10 * NS_PER_S + 20
        );
    }

    fn sample_camera_info() -> CameraInfo {
        CameraInfo {
            header: Header {
                seq: 11,
                stamp_ns: 5 * NS_PER_S + 6,
                frame_id: "cam".into(),
            },
            height: 480,
            width: 640,
            distortion_model: "plumb_bob".into(),
            d: vec![0.1, -0.2, 0.001, 0.002, 0.05],
            k: [600.0, 0.0, 320.0, 0.0, 601.0, 240.0, 0.0, 0.0, 1.0],
            r: [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0],
            p: seq(12, 100.0).try_into().unwrap(),
            binning_x: 1,
            binning_y: 2,
            roi: RegionOfInterest {
                x_offset: 3,
                y_offset: 4,
                height: 5,
                width: 6,
                do_rectify: true,
            },
        }
    }

    #[test]
    fn camera_info_cdr_matches_hand_layout() {
        let c = sample_camera_info();
        let mut v = CDR_LE.to_vec(); // encapsulation
        i32le(&mut v, 5); // [0..4) stamp.sec
        u32le(&mut v, 6); // [4..8) stamp.nanosec
        u32le(&mut v, 4); // [8..12) frame_id length
        v.extend_from_slice(b"cam\0"); // [12..16)
        u32le(&mut v, 480); // [16..20) height
        u32le(&mut v, 640); // [20..24) width
        u32le(&mut v, 10); // [24..28) distortion_model length "plumb_bob" + NUL
        v.extend_from_slice(b"plumb_bob\0"); // [28..38)
        pad(&mut v, 2); // [38..40) align the d count to 4
        u32le(&mut v, 5); // [40..44) d count
        pad(&mut v, 4); // [44..48) align the first f64 to 8
        f64s(&mut v, &c.d); // [48..88) d
        f64s(&mut v, &c.k); // [88..160) k[9]
        f64s(&mut v, &c.r); // [160..232) r[9]
        f64s(&mut v, &c.p); // [232..328) p[12]
        u32le(&mut v, 1); // [328..332) binning_x
        u32le(&mut v, 2); // [332..336) binning_y
        u32le(&mut v, 3); // [336..340) roi.x_offset
        u32le(&mut v, 4); // [340..344) roi.y_offset
        u32le(&mut v, 5); // [344..348) roi.height
        u32le(&mut v, 6); // [348..352) roi.width
        v.push(1); // [352] roi.do_rectify
        assert_eq!(v.len(), 4 + 353);
        let mut want = c;
        want.header.seq = 0;
        assert_eq!(CameraInfo::decode(Serialization::Cdr, &v).unwrap(), want);
        assert_eq!(want.encode(Serialization::Cdr), v);
    }

    fn sample_tf() -> TfMessage {
        TfMessage {
            transforms: vec![
                TransformStamped {
                    header: Header {
                        seq: 1,
                        stamp_ns: 2 * NS_PER_S + 3,
                        frame_id: "world".into(),
                    },
                    child_frame_id: "cam".into(),
                    transform: Transform {
                        translation: [1.0, 2.0, 3.0],
                        rotation: [0.0, 0.0, 0.0, 1.0],
                    },
                },
                TransformStamped {
                    header: Header {
                        seq: 2,
                        stamp_ns: 4 * NS_PER_S + 5,
                        frame_id: "a".into(),
                    },
                    child_frame_id: "bc".into(),
                    transform: Transform {
                        translation: [-1.0, -2.0, -3.0],
                        rotation: [0.5, 0.5, 0.5, 0.5],
                    },
                },
            ],
        }
    }

    #[test]
    fn tf_message_cdr_matches_hand_layout() {
        let mut v = CDR_LE.to_vec(); // encapsulation
        u32le(&mut v, 2); // [0..4) transforms count

        // transforms[0]
        i32le(&mut v, 2); // [4..8) stamp.sec
        u32le(&mut v, 3); // [8..12) stamp.nanosec
        u32le(&mut v, 6); // [12..16) frame_id length "world" + NUL
        v.extend_from_slice(b"world\0"); // [16..22)
        pad(&mut v, 2); // [22..24) align the child_frame_id length
        u32le(&mut v, 4); // [24..28) child_frame_id length "cam" + NUL
        v.extend_from_slice(b"cam\0"); // [28..32)
        f64s(&mut v, &[1.0, 2.0, 3.0]); // [32..56) translation (already aligned to 8)
        f64s(&mut v, &[0.0, 0.0, 0.0, 1.0]); // [56..88) rotation

        // transforms[1]
        i32le(&mut v, 4); // [88..92) stamp.sec
        u32le(&mut v, 5); // [92..96) stamp.nanosec
        u32le(&mut v, 2); // [96..100) frame_id length "a" + NUL
        v.extend_from_slice(b"a\0"); // [100..102)
        pad(&mut v, 2); // [102..104)
        u32le(&mut v, 3); // [104..108) child_frame_id length "bc" + NUL
        v.extend_from_slice(b"bc\0"); // [108..111)
        pad(&mut v, 1); // [111..112) align translation to 8
        f64s(&mut v, &[-1.0, -2.0, -3.0]); // [112..136)
        f64s(&mut v, &[0.5, 0.5, 0.5, 0.5]); // [136..168)
        assert_eq!(v.len(), 4 + 168);
        let mut want = sample_tf();
        for t in &mut want.transforms {
            t.header.seq = 0;
        }
        assert_eq!(TfMessage::decode(Serialization::Cdr, &v).unwrap(), want);
        assert_eq!(want.encode(Serialization::Cdr), v);
    }

    #[test]
    fn transform_and_float32_hand_layouts() {
        // geometry_msgs/Transform in ROS 1: 7 packed f64.
        let mut v = Vec::new();
        f64s(&mut v, &[1.0, 2.0, 3.0, 0.0, 0.0, 0.0, 1.0]);
        let t = Transform::decode(Serialization::Ros1, &v).unwrap();
        assert_eq!(t.translation, [1.0, 2.0, 3.0]);
        assert_eq!(t.rotation, [0.0, 0.0, 0.0, 1.0]);
        // std_msgs/Float32 in CDR: encapsulation then one f32.
        let mut v = CDR_LE.to_vec();
        v.extend_from_slice(&0.001f32.to_le_bytes());
        assert_eq!(Float32::decode(Serialization::Cdr, &v).unwrap().data, 0.001);
    }

    /// One valid encoding of every type in `ser`.
    fn encodings(ser: Serialization) -> Vec<(&'static str, Vec<u8>)> {
        let ci = sample_camera_info();
        vec![
            ("Image", sample_image().encode(ser)),
            (
                "CompressedImage",
                CompressedImage {
                    header: sample_image().header,
                    format: "jpeg".into(),
                    data: &PIXELS,
                }
                .encode(ser),
            ),
            ("CameraInfo", ci.encode(ser)),
            ("Imu", sample_imu().encode(ser)),
            ("TransformStamped", sample_tf().transforms[1].encode(ser)),
            ("TfMessage", sample_tf().encode(ser)),
            ("Transform", sample_tf().transforms[0].transform.encode(ser)),
            ("Float32", Float32 { data: -2.5 }.encode(ser)),
        ]
    }

    /// Decodes `bytes` as the type `name`; true when it decoded.
    fn decode_as(name: &str, ser: Serialization, bytes: &[u8]) -> bool {
        match name {
            "Image" => Image::decode(ser, bytes).is_ok(),
            "CompressedImage" => CompressedImage::decode(ser, bytes).is_ok(),
            "CameraInfo" => CameraInfo::decode(ser, bytes).is_ok(),
            "Imu" => Imu::decode(ser, bytes).is_ok(),
            "TransformStamped" => TransformStamped::decode(ser, bytes).is_ok(),
            "TfMessage" => TfMessage::decode(ser, bytes).is_ok(),
            "Transform" => Transform::decode(ser, bytes).is_ok(),
            "Float32" => Float32::decode(ser, bytes).is_ok(),
            other => panic!("no type {other}"),
        }
    }

    fn round_trip<'a, M: RosMessage<'a> + PartialEq + std::fmt::Debug>(
        m: &M,
        ser: Serialization,
        bytes: &'a mut Vec<u8>,
    ) {
        *bytes = m.encode(ser);
        let back = M::decode(ser, bytes).unwrap();
        assert_eq!(&back, m, "{ser:?}");
    }

    #[test]
    fn every_type_round_trips_in_both_serialisations() {
        for ser in [Serialization::Cdr, Serialization::Ros1] {
            let seq = |mut h: Header| {
                if ser == Serialization::Cdr {
                    h.seq = 0;
                }
                h
            };
            let mut buf = Vec::new();
            let mut img = sample_image();
            img.header = seq(img.header);
            round_trip(&img, ser, &mut buf);
            let mut buf = Vec::new();
            let cimg = CompressedImage {
                header: seq(sample_image().header),
                format: "rgb8; jpeg compressed bgr8".into(),
                data: &PIXELS,
            };
            round_trip(&cimg, ser, &mut buf);
            let mut ci = sample_camera_info();
            ci.header = seq(ci.header);
            round_trip(&ci, ser, &mut Vec::new());
            ci.d.clear(); // an empty sequence
            ci.distortion_model.clear(); // an empty string
            round_trip(&ci, ser, &mut Vec::new());
            let mut imu = sample_imu();
            imu.header = seq(imu.header);
            round_trip(&imu, ser, &mut Vec::new());
            let mut tf = sample_tf();
            for t in &mut tf.transforms {
                t.header = seq(t.header.clone());
            }
            round_trip(&tf, ser, &mut Vec::new());
            round_trip(&tf.transforms[0], ser, &mut Vec::new());
            round_trip(&tf.transforms[1].transform, ser, &mut Vec::new());
            round_trip(&TfMessage::default(), ser, &mut Vec::new());
            round_trip(&Float32 { data: 1.5e-3 }, ser, &mut Vec::new());
            // A negative ROS 2 stamp survives CDR; ROS 1 time is unsigned.
            if ser == Serialization::Cdr {
                let mut h = imu.clone();
                h.header.stamp_ns = -1_500_000_000;
                round_trip(&h, ser, &mut Vec::new());
            }
        }
    }

    #[test]
    fn short_and_invalid_fields_are_named() {
        let v = sample_imu().encode(Serialization::Ros1);
        match Imu::decode(Serialization::Ros1, &v[..v.len() - 1]) {
            Err(MsgError::Short { field, .. }) => {
                assert_eq!(field, "linear_acceleration_covariance")
            }
            other => panic!("{other:?}"),
        }
        // A data count of 0xFFFFFFFF is short, not an allocation.
        let mut v = sample_image().encode(Serialization::Ros1);
        let n = v.len();
        v[n - 10..n - 6].copy_from_slice(&u32::MAX.to_le_bytes());
        match Image::decode(Serialization::Ros1, &v) {
            Err(MsgError::Short { field, need, .. }) => {
                assert_eq!((field, need), ("data", u32::MAX as usize))
            }
            other => panic!("{other:?}"),
        }
        // Invalid UTF-8 in the frame id.
        let mut v = sample_image().encode(Serialization::Ros1);
        v[16] = 0xFF;
        match Image::decode(Serialization::Ros1, &v) {
            Err(MsgError::Invalid(m)) => assert!(m.contains("header.frame_id"), "{m}"),
            other => panic!("{other:?}"),
        }
        // A CDR string without its NUL.
        let mut v = sample_image().encode(Serialization::Cdr);
        v[4 + 15] = b'x';
        match Image::decode(Serialization::Cdr, &v) {
            Err(MsgError::Invalid(m)) => assert!(m.contains("NUL"), "{m}"),
            other => panic!("{other:?}"),
        }
        // An XCDR2 / parameter-list encapsulation is refused clearly.
        let mut v = sample_image().encode(Serialization::Cdr);
        v[1] = 0x07;
        match Image::decode(Serialization::Cdr, &v) {
            Err(MsgError::Invalid(m)) => assert!(m.contains("0x0007"), "{m}"),
            other => panic!("{other:?}"),
        }
        assert!(matches!(
            Float32::decode(Serialization::Cdr, &[0, 1]),
            Err(MsgError::Short { .. })
        ));
        assert!(matches!(
            header_stamp_ns(Serialization::Ros1, &[0; 11]),
            Err(MsgError::Short {
                field: "header.stamp",
                ..
            })
        ));
    }

    #[test]
    fn definitions_and_md5_sums_look_right() {
        assert_eq!(sep!().len(), 81);
        assert!(Image::ROS2_DEFINITION.starts_with("std_msgs/Header header\nuint32 height\n"));
        assert!(Image::ROS2_DEFINITION.contains("\nMSG: builtin_interfaces/Time\nint32 sec\n"));
        assert!(Imu::ROS1_DEFINITION.contains("\nMSG: std_msgs/Header\nuint32 seq\n"));
        assert!(TfMessage::ROS1_DEFINITION.contains("MSG: geometry_msgs/Quaternion\n"));
        for md5 in [
            Image::ROS1_MD5,
            CompressedImage::ROS1_MD5,
            CameraInfo::ROS1_MD5,
            Imu::ROS1_MD5,
            TransformStamped::ROS1_MD5,
            TfMessage::ROS1_MD5,
            Transform::ROS1_MD5,
            Float32::ROS1_MD5,
        ] {
            assert!(md5.len() == 32 && md5.bytes().all(|b| b.is_ascii_hexdigit()));
        }
    }

    use crate::test_rng::Rng;

    /// Applies one to three random mutations.
    fn mutate(rng: &mut Rng, v: &mut Vec<u8>) {
        for _ in 0..1 + rng.below(3) {
            match rng.below(5) {
                0 if !v.is_empty() => {
                    let i = rng.below(v.len());
                    v[i] ^= 1 << rng.below(8);
                }
                1 => v.truncate(rng.below(v.len() + 1)),
                2 => {
                    let i = rng.below(v.len() + 1);
                    v.insert(i, rng.next() as u8);
                }
                3 if v.len() >= 4 => {
                    // A length or count set to 0xFFFFFFFF (at a 4-aligned or any offset).
                    let mut i = rng.below(v.len() - 3);
                    if rng.below(2) == 0 {
                        i &= !3;
                    }
                    v[i..i + 4].copy_from_slice(&u32::MAX.to_le_bytes());
                }
                _ if !v.is_empty() => {
                    let i = rng.below(v.len());
                    v[i] = rng.next() as u8;
                }
                _ => {}
            }
        }
    }

    #[test]
    fn mutated_messages_never_panic() {
        let mut rng = Rng(0x9E37_79B9_7F4A_7C15);
        let mut decoded = 0usize;
        let mut refused = 0usize;
        for ser in [Serialization::Cdr, Serialization::Ros1] {
            for (name, valid) in encodings(ser) {
                assert!(decode_as(name, ser, &valid), "{name} {ser:?}");
                for _ in 0..2_000 {
                    let mut v = valid.clone();
                    mutate(&mut rng, &mut v);
                    if decode_as(name, ser, &v) {
                        decoded += 1;
                    } else {
                        refused += 1;
                    }
                    let _ = header_stamp_ns(ser, &v);
                }
            }
        }
        // Both outcomes happen: the mutations are neither all harmless nor all fatal.
        assert!(decoded > 1_000 && refused > 1_000, "{decoded} {refused}");
    }
}
