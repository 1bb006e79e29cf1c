"""Self-check of the Cyclone type declarations (ros2_types.py) against `rotrack sim`'s MCAP,
no node needed.

The sim writes ROS 2 CDR (`--format mcap`); Cyclone's own CDR decoder (independent of ours) must
read every message, re-serialise it to the same bytes, and give values that agree with the
sequence folder the sim keeps beside the recording (camera.toml, times.txt, imu.csv, the PNGs).
The MCAP's ros2msg schemas must list the same fields, in the same order and types, as the
declarations.
"""

import math
import re
import struct
import zlib

import pytest

import dds_harness as h
import ros2_types as rt
from msg_schema import declared_fields, parse_ros2msg, ros_name_of_class

EXPECTED_TOPICS = {
    h.COLOR_TOPIC: "sensor_msgs/msg/Image",
    h.COLOR_INFO_TOPIC: "sensor_msgs/msg/CameraInfo",
    h.DEPTH_TOPIC: "sensor_msgs/msg/Image",
    h.DEPTH_INFO_TOPIC: "sensor_msgs/msg/CameraInfo",
    h.IMU_TOPIC: "sensor_msgs/msg/Imu",
    h.TF_STATIC_TOPIC: "tf2_msgs/msg/TFMessage",
}
FRAMES = 40


@pytest.fixture(scope="module")
def rec(occ40):
    return h.Recording(occ40[1])


@pytest.fixture(scope="module")
def decoded(rec):
    """topic -> decoded objects (Cyclone's deserialize), images without their pixel lists."""
    out = {}
    for m in rec.messages:
        out.setdefault(m.topic, []).append(rec.decode(m))
    return out


def test_inspect_lists_the_topics(occ40):
    out = h.run_cli(["inspect", occ40[1]]).stdout
    for topic, ros_type in EXPECTED_TOPICS.items():
        assert re.search(rf"^\s*{re.escape(topic)}\s+{re.escape(ros_type)}\s", out, re.M), (
            f"`rotrack inspect` does not list {topic} as {ros_type}:\n{out}")
    assert "640x480 rgb8" in out and "16UC1" in out, out


def test_channels_and_schemas_match_the_declarations(rec):
    assert rec.channels == EXPECTED_TOPICS
    assert set(rec.message_encodings.values()) == {"cdr"}
    by_name = {ros_name_of_class(c): c for c in rt.ROS_TYPES.values()}
    problems = []
    for ros_type, (encoding, text) in rec.schemas.items():
        assert encoding == "ros2msg", (ros_type, encoding)
        top = ros_name_of_class(rt.ROS_TYPES[ros_type])
        for name, fields in parse_ros2msg(text, top).items():
            cls = by_name.get(name)
            if cls is None:
                problems.append(f"{ros_type}: schema type {name} is not declared")
                continue
            mine = declared_fields(cls)
            if mine != fields:
                problems.append(f"{ros_type}: {name}\n  schema   {fields}\n  declared {mine}")
    assert not problems, "\n".join(problems)


# --- CDR: Cyclone decodes and re-encodes every message --------------------------------------


def test_every_message_round_trips_through_cyclone(rec):
    counts = {}
    problems = []
    for m in rec.messages:
        obj = rt.ROS_TYPES[m.ros_type].deserialize(m.data)
        again = obj.serialize(use_version_2=False)
        counts[m.topic] = counts.get(m.topic, 0) + 1
        if again == m.data:
            continue
        short, long_ = sorted((again, m.data), key=len)
        pad = long_[len(short):]
        if long_.startswith(short) and len(pad) <= 3 and not any(pad):
            continue  # trailing alignment padding only
        first = next((i for i, (a, b) in enumerate(zip(again, m.data)) if a != b), len(short))
        problems.append(
            f"{m.topic} #{counts[m.topic]}: {len(m.data)} bytes recorded, {len(again)} "
            f"re-serialised, first difference at byte {first}: "
            f"recorded {m.data[first:first + 16].hex()} cyclone {again[first:first + 16].hex()}")
    assert not problems, "\n".join(problems[:20])
    assert counts[h.COLOR_TOPIC] == FRAMES and counts[h.DEPTH_TOPIC] == FRAMES
    assert counts[h.TF_STATIC_TOPIC] == 1
    # encapsulation: plain CDR little-endian (XCDR1), as ROS 2 writes it
    assert {m.data[:4] for m in rec.messages} == {b"\x00\x01\x00\x00"}


# --- values ---------------------------------------------------------------------------------


def _read_toml_floats(path):
    """The few `key = number` lines of camera.toml, per [table] (no TOML library on 3.9/3.10)."""
    out, table = {}, ""
    for line in path.read_text().splitlines():
        s = line.split("#", 1)[0].strip()
        if s.startswith("["):
            table = s.strip("[]")
        elif "=" in s:
            k, v = (x.strip() for x in s.split("=", 1))
            try:
                out[f"{table}.{k}"] = float(v)
            except ValueError:
                pass
    return out


def test_images_make_sense(decoded, occ40):
    color, depth = decoded[h.COLOR_TOPIC], decoded[h.DEPTH_TOPIC]
    for name, imgs, enc, bpp in (("colour", color, "rgb8", 3), ("depth", depth, "16UC1", 2)):
        for i, im in enumerate(imgs):
            where = f"{name} #{i + 1}"
            assert (im.width, im.height, im.encoding) == (640, 480, enc), where
            assert im.step == im.width * bpp and len(im.data) == im.step * im.height, where
            assert im.is_bigendian == 0, where
            assert im.header.frame_id, where
    cs = [rt.stamp_ns(im.header.stamp) for im in color]
    assert all(b > a for a, b in zip(cs, cs[1:])), f"colour stamps not increasing: {cs}"
    assert [rt.stamp_ns(im.header.stamp) for im in depth] == cs, "depth stamps != colour stamps"
    assert {im.header.frame_id for im in depth} == {im.header.frame_id for im in color}, (
        "aligned depth should be in the colour optical frame")
    # 30 frames/s, as times.txt says (its times are relative to the first frame)
    times = [float(l.split(",")[1]) for l in (occ40[0] / "occ" / "times.txt").read_text().split()]
    assert len(times) == FRAMES
    for i, (s, t) in enumerate(zip(cs, times)):
        assert abs((s - cs[0]) * 1e-9 - t) < 1e-5, f"frame {i + 1}: stamp {s} vs times.txt {t}"
    assert any(any(im.data[::997]) for im in depth), "depth is all zero"


def test_camera_info_makes_sense(decoded, occ40):
    cam = _read_toml_floats(occ40[0] / "occ" / "camera.toml")
    stamps = [rt.stamp_ns(im.header.stamp) for im in decoded[h.COLOR_TOPIC]]
    for topic in (h.COLOR_INFO_TOPIC, h.DEPTH_INFO_TOPIC):
        infos = decoded[topic]
        assert [rt.stamp_ns(ci.header.stamp) for ci in infos] == stamps, topic
        for ci in infos:
            assert (ci.width, ci.height) == (640, 480), topic
            assert ci.distortion_model in ("plumb_bob", "rational_polynomial", "equidistant", "")
            assert all(math.isfinite(v) for v in ci.d), ci.d
            k = ci.k
            assert (k[0], k[4], k[2], k[5]) == (cam["color.fx"], cam["color.fy"],
                                                cam["color.cx"], cam["color.cy"]), (topic, k)
            assert (k[1], k[3], k[6], k[7], k[8]) == (0, 0, 0, 0, 1), (topic, k)
            assert list(ci.r) == [1, 0, 0, 0, 1, 0, 0, 0, 1], (topic, ci.r)
            p = ci.p
            assert (p[0], p[2], p[5], p[6], p[10]) == (k[0], k[2], k[4], k[5], 1.0), (topic, p)
            assert (ci.binning_x, ci.binning_y) in ((0, 0), (1, 1))
            assert ci.header.frame_id == decoded[h.COLOR_TOPIC][0].header.frame_id


def test_imu_makes_sense(decoded, occ40):
    imu = decoded[h.IMU_TOPIC]
    stamps = [rt.stamp_ns(s.header.stamp) for s in imu]
    assert all(b > a for a, b in zip(stamps, stamps[1:])), "IMU stamps not increasing"
    rows = [l.split(",") for l in (occ40[0] / "occ" / "imu.csv").read_text().split()[1:]]
    assert len(rows) == len(imu), f"{len(imu)} IMU messages, imu.csv has {len(rows)} rows"
    t0 = rt.stamp_ns(decoded[h.COLOR_TOPIC][0].header.stamp)
    norms = []
    for i, (s, r) in enumerate(zip(imu, rows)):
        g = (s.angular_velocity.x, s.angular_velocity.y, s.angular_velocity.z)
        a = (s.linear_acceleration.x, s.linear_acceleration.y, s.linear_acceleration.z)
        assert all(math.isfinite(v) for v in g + a), f"IMU #{i + 1}: {g} {a}"
        # imu.csv: t (s from the first frame), gyro, accel, as Rust prints f64 (round-trips)
        assert abs((stamps[i] - t0) * 1e-9 - float(r[0])) < 1e-6, (i, stamps[i], r[0])
        assert g + a == tuple(float(v) for v in r[1:7]), f"IMU #{i + 1}: {g + a} vs {r}"
        norms.append(math.sqrt(sum(v * v for v in a)))
    assert 7.0 < sum(norms) / len(norms) < 13.0, "accelerometer should see about 1 g"
    assert stamps[0] <= t0, "IMU should start no later than the first frame"
    period = (stamps[-1] - stamps[0]) / (len(stamps) - 1) * 1e-9
    assert abs(period - 1 / 200.0) < 1e-4, f"IMU period {period} s, camera.toml says 200 Hz"


def test_tf_static_links_the_frames(decoded):
    (tf,) = decoded[h.TF_STATIC_TOPIC]
    assert tf.transforms
    edges = {}
    for t in tf.transforms:
        q = t.transform.rotation
        assert abs(q.x * q.x + q.y * q.y + q.z * q.z + q.w * q.w - 1.0) < 1e-9, t
        assert t.header.frame_id and t.child_frame_id, t
        edges.setdefault(t.header.frame_id, set()).add(t.child_frame_id)
        edges.setdefault(t.child_frame_id, set()).add(t.header.frame_id)
    cam = decoded[h.COLOR_TOPIC][0].header.frame_id
    imu = decoded[h.IMU_TOPIC][0].header.frame_id
    seen, todo = {cam}, [cam]
    while todo:
        for n in edges.get(todo.pop(), ()):
            if n not in seen:
                seen.add(n)
                todo.append(n)
    assert imu in seen, f"/tf_static does not connect {cam} to {imu}: {edges}"


# --- pixels: the first frame's MCAP images equal the folder's PNGs --------------------------


def _png_pixels(path):
    """Decodes a non-interlaced 8-bit RGB or 16-bit grey PNG: (width, height, bytes per pixel,
    raw rows without filter bytes, PNG byte order)."""
    b = path.read_bytes()
    assert b[:8] == b"\x89PNG\r\n\x1a\n"
    i, idat = 8, b""
    while i < len(b):
        n, kind = struct.unpack(">I4s", b[i:i + 8])
        body = b[i + 8:i + 8 + n]
        if kind == b"IHDR":
            w, hgt, depth, color_type, _, _, interlace = struct.unpack(">IIBBBBB", body)
        elif kind == b"IDAT":
            idat += body
        i += 12 + n
    assert interlace == 0
    bpp = {(8, 2): 3, (16, 0): 2}[(depth, color_type)]
    raw = zlib.decompress(idat)
    stride = w * bpp
    out = bytearray(stride * hgt)
    prev = bytearray(stride)
    for y in range(hgt):
        f = raw[y * (stride + 1)]
        line = bytearray(raw[y * (stride + 1) + 1:(y + 1) * (stride + 1)])
        if f == 1:
            for x in range(bpp, stride):
                line[x] = (line[x] + line[x - bpp]) & 255
        elif f == 2:
            line = bytearray((a + c) & 255 for a, c in zip(line, prev))
        elif f == 3:
            for x in range(stride):
                left = line[x - bpp] if x >= bpp else 0
                line[x] = (line[x] + ((left + prev[x]) >> 1)) & 255
        elif f == 4:
            for x in range(stride):
                a = line[x - bpp] if x >= bpp else 0
                c = prev[x - bpp] if x >= bpp else 0
                bb = prev[x]
                p = a + bb - c
                pa, pb, pc = abs(p - a), abs(p - bb), abs(p - c)
                pred = a if pa <= pb and pa <= pc else (bb if pb <= pc else c)
                line[x] = (line[x] + pred) & 255
        else:
            assert f == 0, f"PNG filter {f}"
        out[y * stride:(y + 1) * stride] = line
        prev = line
    return w, hgt, bpp, bytes(out)


def test_first_frame_pixels_equal_the_pngs(decoded, occ40):
    seq = occ40[0] / "occ"
    color = decoded[h.COLOR_TOPIC][0]
    w, hgt, bpp, px = _png_pixels(seq / "img1" / "000001.png")
    assert (w, hgt, bpp) == (color.width, color.height, 3)
    assert bytes(color.data) == px, "colour frame 1: rgb8 bytes differ from img1/000001.png"
    depth = decoded[h.DEPTH_TOPIC][0]
    w, hgt, bpp, px = _png_pixels(seq / "depth" / "000001.png")
    assert (w, hgt, bpp) == (depth.width, depth.height, 2)
    # PNG stores 16-bit samples big-endian; 16UC1 with is_bigendian 0 is little-endian
    swapped = bytearray(px)
    swapped[0::2], swapped[1::2] = px[1::2], px[0::2]
    assert bytes(depth.data) == bytes(swapped), "depth frame 1 differs from depth/000001.png"
