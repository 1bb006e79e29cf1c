//! The cursor that reads ROS 2 CDR and ROS 1 serialisation, and the writer that encodes them.

use crate::container::Serialization;
use crate::msgs::types::{Header, MsgError, Transform, TransformStamped};

pub(crate) const NS_PER_S: i64 = 1_000_000_000;

/// A cursor over one serialised message.
pub(crate) struct Reader<'a> {
    pub(crate) buf: &'a [u8],
    pub(crate) pos: usize,
    /// Where CDR alignment is counted from (the end of the encapsulation header).
    pub(crate) origin: usize,
    pub(crate) cdr: bool,
    pub(crate) big_endian: bool,
}

impl<'a> Reader<'a> {
    pub(crate) fn new(ser: Serialization, buf: &'a [u8]) -> Result<Self, MsgError> {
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
    pub(crate) fn align(&mut self, n: usize) {
        if self.cdr && n > 1 {
            let rel = self.pos - self.origin;
            let pad = (n - rel % n) % n;
            // Past the end: the next read reports the field as short.
            self.pos = (self.pos + pad).min(self.buf.len());
        }
    }

    pub(crate) fn left(&self) -> usize {
        self.buf.len() - self.pos
    }

    pub(crate) fn take(&mut self, n: usize, field: &'static str) -> Result<&'a [u8], MsgError> {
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

    pub(crate) fn fixed<const N: usize>(
        &mut self,
        field: &'static str,
    ) -> Result<[u8; N], MsgError> {
        self.align(N);
        let mut out = [0u8; N];
        out.copy_from_slice(self.take(N, field)?);
        if self.big_endian {
            out.reverse();
        }
        Ok(out)
    }

    pub(crate) fn u8(&mut self, field: &'static str) -> Result<u8, MsgError> {
        Ok(self.take(1, field)?[0])
    }

    pub(crate) fn bool(&mut self, field: &'static str) -> Result<bool, MsgError> {
        Ok(self.u8(field)? != 0)
    }

    pub(crate) fn u32(&mut self, field: &'static str) -> Result<u32, MsgError> {
        Ok(u32::from_le_bytes(self.fixed(field)?))
    }

    pub(crate) fn i32(&mut self, field: &'static str) -> Result<i32, MsgError> {
        Ok(i32::from_le_bytes(self.fixed(field)?))
    }

    pub(crate) fn f32(&mut self, field: &'static str) -> Result<f32, MsgError> {
        Ok(f32::from_le_bytes(self.fixed(field)?))
    }

    pub(crate) fn f64(&mut self, field: &'static str) -> Result<f64, MsgError> {
        Ok(f64::from_le_bytes(self.fixed(field)?))
    }

    pub(crate) fn f64_array<const N: usize>(
        &mut self,
        field: &'static str,
    ) -> Result<[f64; N], MsgError> {
        let mut out = [0.0; N];
        for v in &mut out {
            *v = self.f64(field)?;
        }
        Ok(out)
    }

    pub(crate) fn f32_array<const N: usize>(
        &mut self,
        field: &'static str,
    ) -> Result<[f32; N], MsgError> {
        let mut out = [0.0; N];
        for v in &mut out {
            *v = self.f32(field)?;
        }
        Ok(out)
    }

    /// A sequence count whose elements take at least `min_elem` bytes each, checked against the
    /// bytes left (so a corrupt count never drives an allocation).
    pub(crate) fn count(
        &mut self,
        field: &'static str,
        min_elem: usize,
    ) -> Result<usize, MsgError> {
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

    /// A sequence of `T` whose elements take at least `min_elem` bytes each (checked with
    /// [`Reader::count`] before the vector is allocated), each read by `elem`.
    pub(crate) fn seq<T>(
        &mut self,
        field: &'static str,
        min_elem: usize,
        mut elem: impl FnMut(&mut Self) -> Result<T, MsgError>,
    ) -> Result<Vec<T>, MsgError> {
        let n = self.count(field, min_elem)?;
        let mut out = Vec::with_capacity(n);
        for _ in 0..n {
            out.push(elem(self)?);
        }
        Ok(out)
    }

    /// `uint8[]`, borrowed.
    pub(crate) fn bytes(&mut self, field: &'static str) -> Result<&'a [u8], MsgError> {
        let n = self.u32(field)? as usize;
        self.take(n, field)
    }

    /// `float64[]`.
    pub(crate) fn f64_seq(&mut self, field: &'static str) -> Result<Vec<f64>, MsgError> {
        let n = self.count(field, 8)?;
        let mut out = Vec::with_capacity(n);
        for _ in 0..n {
            out.push(self.f64(field)?);
        }
        Ok(out)
    }

    pub(crate) fn string(&mut self, field: &'static str) -> Result<String, MsgError> {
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
    pub(crate) fn time(&mut self, field: &'static str) -> Result<i64, MsgError> {
        let sec = if self.cdr {
            i64::from(self.i32(field)?)
        } else {
            i64::from(self.u32(field)?)
        };
        let nsec = i64::from(self.u32(field)?);
        // |sec| < 2^32 and nsec < 2^32: no overflow.
        Ok(sec * NS_PER_S + nsec)
    }

    /// `builtin_interfaces/Duration` (i32 sec, u32 nanosec; the same two fields in ROS 1 rules) in
    /// nanoseconds. A nanosec of 10⁹ or more (outside the definition's range) is added as it is,
    /// as rclcpp does; |sec| ≤ 2³¹ and nanosec < 2³² cannot overflow.
    pub(crate) fn duration(&mut self, field: &'static str) -> Result<i64, MsgError> {
        let sec = i64::from(self.i32(field)?);
        let nsec = i64::from(self.u32(field)?);
        Ok(sec * NS_PER_S + nsec)
    }

    pub(crate) fn header(&mut self) -> Result<Header, MsgError> {
        let seq = if self.cdr { 0 } else { self.u32("header.seq")? };
        let stamp_ns = self.time("header.stamp")?;
        let frame_id = self.string("header.frame_id")?;
        Ok(Header {
            seq,
            stamp_ns,
            frame_id,
        })
    }

    pub(crate) fn vector3(&mut self, field: &'static str) -> Result<[f64; 3], MsgError> {
        self.f64_array(field)
    }

    pub(crate) fn quaternion(&mut self, field: &'static str) -> Result<[f64; 4], MsgError> {
        self.f64_array(field)
    }

    pub(crate) fn transform(&mut self) -> Result<Transform, MsgError> {
        Ok(Transform {
            translation: self.vector3("transform.translation")?,
            rotation: self.quaternion("transform.rotation")?,
        })
    }

    pub(crate) fn transform_stamped(&mut self) -> Result<TransformStamped, MsgError> {
        Ok(TransformStamped {
            header: self.header()?,
            child_frame_id: self.string("child_frame_id")?,
            transform: self.transform()?,
        })
    }
}

/// Lengths are `u32` on the wire; a longer field (over 4 GiB) cannot be represented.
pub(crate) fn wire_len(n: usize) -> u32 {
    u32::try_from(n).unwrap_or(u32::MAX)
}

/// The encoder matching [`Reader`] (always little endian).
pub(crate) struct Writer {
    pub(crate) buf: Vec<u8>,
    pub(crate) origin: usize,
    pub(crate) cdr: bool,
}

impl Writer {
    pub(crate) fn new(ser: Serialization, capacity: usize) -> Self {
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

    pub(crate) fn align(&mut self, n: usize) {
        if self.cdr && n > 1 {
            let rel = self.buf.len() - self.origin;
            let pad = (n - rel % n) % n;
            self.buf.resize(self.buf.len() + pad, 0);
        }
    }

    pub(crate) fn bool(&mut self, v: bool) {
        self.buf.push(u8::from(v));
    }

    pub(crate) fn u32(&mut self, v: u32) {
        self.align(4);
        self.buf.extend_from_slice(&v.to_le_bytes());
    }

    pub(crate) fn i32(&mut self, v: i32) {
        self.align(4);
        self.buf.extend_from_slice(&v.to_le_bytes());
    }

    pub(crate) fn f32(&mut self, v: f32) {
        self.align(4);
        self.buf.extend_from_slice(&v.to_le_bytes());
    }

    pub(crate) fn f64(&mut self, v: f64) {
        self.align(8);
        self.buf.extend_from_slice(&v.to_le_bytes());
    }

    pub(crate) fn f64s(&mut self, vs: &[f64]) {
        for &v in vs {
            self.f64(v);
        }
    }

    pub(crate) fn f32s(&mut self, vs: &[f32]) {
        for &v in vs {
            self.f32(v);
        }
    }

    /// A sequence: the `u32` count, then each element written by `elem`.
    pub(crate) fn seq<T>(&mut self, items: &[T], mut elem: impl FnMut(&mut Self, &T)) {
        self.u32(wire_len(items.len()));
        for item in items {
            elem(self, item);
        }
    }

    pub(crate) fn bytes(&mut self, b: &[u8]) {
        self.u32(wire_len(b.len()));
        self.buf.extend_from_slice(b);
    }

    pub(crate) fn f64_seq(&mut self, vs: &[f64]) {
        self.u32(wire_len(vs.len()));
        self.f64s(vs);
    }

    pub(crate) fn string(&mut self, s: &str) {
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
    pub(crate) fn time(&mut self, stamp_ns: i64) {
        let sec = stamp_ns.div_euclid(NS_PER_S);
        let nsec = stamp_ns.rem_euclid(NS_PER_S) as u32;
        if self.cdr {
            // ROS 2 `Time` is laid out and saturates as `Duration` does.
            self.duration(stamp_ns);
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

    /// Writes a `builtin_interfaces/Duration` normalised to `0 <= nanosec < 10⁹` (so a negative
    /// duration has a negative `sec`); one outside ±2³¹ s saturates to the nearest representable.
    pub(crate) fn duration(&mut self, ns: i64) {
        let sec = ns.div_euclid(NS_PER_S);
        let nsec = ns.rem_euclid(NS_PER_S) as u32;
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
    }

    pub(crate) fn header(&mut self, h: &Header) {
        if !self.cdr {
            self.u32(h.seq);
        }
        self.time(h.stamp_ns);
        self.string(&h.frame_id);
    }

    pub(crate) fn transform(&mut self, t: &Transform) {
        self.f64s(&t.translation);
        self.f64s(&t.rotation);
    }

    pub(crate) fn transform_stamped(&mut self, t: &TransformStamped) {
        self.header(&t.header);
        self.string(&t.child_frame_id);
        self.transform(&t.transform);
    }
}
