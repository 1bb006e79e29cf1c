"""Shared plumbing for the DDS interop tests: the `rotrack` CLI, recordings, reference outputs,
Cyclone DDS writers/readers with ROS 2 conventions, and the node process.

Everything here runs on loopback (CYCLONEDDS_URI, set by conftest.py before any participant is
created) in a domain of its own per test (ROS_DOMAIN_ID for the node, the same id for Cyclone).
Every subprocess has a timeout and is killed at the end.
"""

import json
import math
import os
import signal
import subprocess
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path

import ros2_types as rt

REPO_ROOT = Path(__file__).resolve().parents[4]

# Cyclone on loopback only: with every interface it would receive each sample twice.
LOOPBACK_URI = (
    "<CycloneDDS><Domain><General><Interfaces><NetworkInterface name=\"lo\"/></Interfaces>"
    "<AllowMulticast>true</AllowMulticast></General></Domain></CycloneDDS>"
)

COLOR_TOPIC = "/camera/color/image_raw"
DEPTH_TOPIC = "/camera/aligned_depth_to_color/image_raw"
COLOR_INFO_TOPIC = "/camera/color/camera_info"
DEPTH_INFO_TOPIC = "/camera/aligned_depth_to_color/camera_info"
IMU_TOPIC = "/camera/imu"
TF_STATIC_TOPIC = "/tf_static"
DETECTIONS_TOPIC = "/detections"
TRACKS_TOPIC = "/rotrack/tracks"
POINTS_TOPIC = "/rotrack/points"
MARKERS_TOPIC = "/rotrack/markers"


# --- the CLI ---------------------------------------------------------------------------------


def cli_path():
    """`$ROTRACK_CLI`, or None."""
    cli = os.environ.get("ROTRACK_CLI")
    return cli if cli else None


def run_cli(args, timeout=120, cwd=REPO_ROOT):
    """Runs `rotrack <args>`; fails with its output when it exits non-zero or times out."""
    cmd = [cli_path()] + [str(a) for a in args]
    try:
        p = subprocess.run(cmd, cwd=cwd, capture_output=True, text=True, timeout=timeout)
    except subprocess.TimeoutExpired as e:
        raise AssertionError(f"`{' '.join(cmd)}` ran past {timeout} s\n{e.stdout}\n{e.stderr}")
    if p.returncode != 0:
        raise AssertionError(
            f"`{' '.join(cmd)}` exited {p.returncode}\n--- stdout\n{p.stdout}\n--- stderr\n{p.stderr}"
        )
    return p


def ros2_command_missing():
    """Why the node tests cannot run (a reason string), or None when `rotrack ros2` exists."""
    cli = cli_path()
    if not cli:
        return "ROTRACK_CLI is not set"
    if not os.access(cli, os.X_OK):
        return f"ROTRACK_CLI={cli} is not an executable"
    try:
        p = subprocess.run([cli, "ros2", "--help"], capture_output=True, text=True, timeout=30)
    except subprocess.TimeoutExpired:
        return f"`{cli} ros2 --help` ran past 30 s"
    if p.returncode != 0:
        first = (p.stderr or p.stdout).strip().splitlines()[:1]
        return f"`{cli} ros2 --help` exited {p.returncode} (no ros2 command yet): {' '.join(first)}"
    return None


# --- domains ---------------------------------------------------------------------------------

_domains_used = set()


def new_domain_id():
    """A ROS_DOMAIN_ID in 1..=200 derived from the pid, different for every call in a session."""
    base = os.getpid() * 7
    for k in range(200):
        d = 1 + (base + 37 * len(_domains_used) + k) % 200
        if d not in _domains_used:
            _domains_used.add(d)
            return d
    raise RuntimeError("no free domain id left in 1..=200")


# --- recordings and reference outputs -------------------------------------------------------


@dataclass
class RecordedMessage:
    topic: str
    ros_type: str
    log_time: int
    data: bytes


class Recording:
    """An MCAP recording's channels, schemas and raw (CDR) messages, in file order."""

    def __init__(self, path):
        from mcap.reader import make_reader

        self.path = Path(path)
        self.channels = {}  # topic -> ros type
        self.message_encodings = {}  # topic -> "cdr"
        self.schemas = {}  # ros type -> (schema encoding, text)
        self.messages = []
        with open(self.path, "rb") as f:
            reader = make_reader(f)
            for schema, channel, message in reader.iter_messages(log_time_order=False):
                self.channels[channel.topic] = schema.name
                self.message_encodings[channel.topic] = channel.message_encoding
                self.schemas[schema.name] = (schema.encoding, schema.data.decode())
                self.messages.append(
                    RecordedMessage(channel.topic, schema.name, message.log_time, bytes(message.data))
                )

    def of(self, topic):
        return [m for m in self.messages if m.topic == topic]

    def decode(self, m):
        return rt.ROS_TYPES[m.ros_type].deserialize(m.data)

    def color_stamps(self):
        """Colour image stamps (ns) in recording order."""
        return [header_stamp_of_cdr(m.data) for m in self.of(COLOR_TOPIC)]


def header_stamp_of_cdr(data):
    """The header stamp (ns) of a CDR message that starts with a std_msgs/Header (no full decode)."""
    sec = int.from_bytes(data[4:8], "little", signed=True)
    nsec = int.from_bytes(data[8:12], "little")
    return sec * 1_000_000_000 + nsec


def read_det_txt(path):
    """MOTChallenge det.txt: frame -> [(left, top, w, h, score)]."""
    out = {}
    for line in Path(path).read_text().splitlines():
        if not line.strip():
            continue
        c = line.split(",")
        out.setdefault(int(float(c[0])), []).append(
            (float(c[2]), float(c[3]), float(c[4]), float(c[5]), float(c[6]))
        )
    return out


@dataclass(frozen=True)
class TrackRow:
    frame: int
    id: int
    left: float
    top: float
    w: float
    h: float
    score: float


def read_run_txt(path):
    rows = []
    for line in Path(path).read_text().splitlines():
        if not line.strip():
            continue
        c = line.split(",")
        rows.append(TrackRow(int(c[0]), int(c[1]), *(float(v) for v in c[2:7])))
    return rows


def read_points_csv(path):
    """`rotrack run`'s points CSV: (frame, id) -> (x, y, z) in metres, columns found by header."""
    lines = [l for l in Path(path).read_text().splitlines() if l.strip()]
    header = [h.strip() for h in lines[0].split(",")]
    col = {name: header.index(name) for name in ("frame", "id", "x", "y", "z")}
    out = {}
    for line in lines[1:]:
        c = line.split(",")
        try:
            xyz = tuple(float(c[col[k]]) for k in ("x", "y", "z"))
        except ValueError:
            continue  # an empty / non-numeric point: no known point for this row
        if all(math.isfinite(v) for v in xyz):
            out[(int(c[col["frame"]]), int(c[col["id"]]))] = xyz
    return out


def external_detector_config(src, dst):
    """Writes `src` (a tracker TOML) to `dst` with its [detector] table replaced by
    `kind = "external"` (no other detector keys)."""
    out = []
    in_detector = False
    for line in Path(src).read_text().splitlines():
        s = line.strip()
        if s.startswith("[") and not s.startswith("[["):
            name = s.strip("[]").strip()
            in_detector = name == "detector" or name.startswith("detector.")
            if name == "detector":
                out.append(line)
                out.append('kind = "external"')
                continue
            if in_detector:
                continue
        if in_detector:
            continue
        out.append(line)
    Path(dst).write_text("\n".join(out) + "\n")
    return dst


# --- what to publish -------------------------------------------------------------------------

# Within one stamp: IMU samples up to the frame first, then camera_info, depth, detections,
# and the colour image last (the frame).
_ORDER = {IMU_TOPIC: 0, COLOR_INFO_TOPIC: 1, DEPTH_INFO_TOPIC: 1, DEPTH_TOPIC: 2,
          DETECTIONS_TOPIC: 3, COLOR_TOPIC: 4}


@dataclass
class Outgoing:
    stamp: int  # ns; -1 for /tf_static (first)
    topic: str
    ros_type: str
    data: bytes = None  # raw CDR from the recording (decoded by Cyclone when published)
    obj: object = None  # or a ready object
    note: str = ""

    def sample(self):
        if self.obj is not None:
            return self.obj
        return rt.ROS_TYPES[self.ros_type].deserialize(self.data)


def detections_message(stamp_ns, frame_id, rows):
    """vision_msgs/Detection2DArray from det.txt rows (left, top, w, h, score), class "0"."""
    header = rt.Header_(stamp=rt.time_from_ns(stamp_ns), frame_id=frame_id)
    dets = []
    for (left, top, w, h, score) in rows:
        dets.append(
            rt.Detection2D_(
                header=rt.Header_(stamp=rt.time_from_ns(stamp_ns), frame_id=frame_id),
                results=[
                    rt.ObjectHypothesisWithPose_(
                        hypothesis=rt.ObjectHypothesis_(class_id="0", score=score)
                    )
                ],
                bbox=rt.BoundingBox2D_(
                    center=rt.Pose2D_(position=rt.Point2D_(x=left + w / 2.0, y=top + h / 2.0)),
                    size_x=w,
                    size_y=h,
                ),
                id="",
            )
        )
    return rt.Detection2DArray_(header=header, detections=dets)


def plan_inputs(rec, det_rows=None, with_detections=True):
    """Every message of the recording plus (optionally) one Detection2DArray per colour frame,
    in publication order: /tf_static first, then by stamp (IMU samples up to a frame's stamp
    before that frame; the colour image last in its stamp)."""
    det_rows = det_rows or {}
    out = []
    color_frame = 0
    for m in rec.messages:
        if m.topic == TF_STATIC_TOPIC:
            out.append(Outgoing(-1, m.topic, m.ros_type, data=m.data))
            continue
        stamp = header_stamp_of_cdr(m.data)
        out.append(Outgoing(stamp, m.topic, m.ros_type, data=m.data))
        if m.topic == COLOR_TOPIC and with_detections:
            color_frame += 1
            frame_id = frame_id_of_cdr(m.data)
            out.append(
                Outgoing(stamp, DETECTIONS_TOPIC, "vision_msgs/msg/Detection2DArray",
                         obj=detections_message(stamp, frame_id, det_rows.get(color_frame, [])))
            )
    seq = {id(o): i for i, o in enumerate(out)}
    out.sort(key=lambda o: (o.stamp, _ORDER.get(o.topic, 5), seq[id(o)]))
    return out


def frame_id_of_cdr(data):
    """The header frame_id of a CDR message that starts with a std_msgs/Header."""
    n = int.from_bytes(data[12:16], "little")
    return data[16:16 + n - 1].decode()


# --- Cyclone side ----------------------------------------------------------------------------


def participant(domain):
    from cyclonedds.domain import DomainParticipant

    return DomainParticipant(domain)


def writer_qos(topic):
    """ROS 2 defaults for a recording's publisher: reliable, volatile; /tf_static transient
    local (as tf2's static broadcaster). Keep-all with a blocking write, so a slow reader
    (the node with --no-drop) holds the publisher back instead of losing samples."""
    from cyclonedds.core import Policy
    from cyclonedds.qos import Qos

    rel = Policy.Reliability.Reliable(max_blocking_time=10_000_000_000)
    if topic == TF_STATIC_TOPIC:
        return Qos(rel, Policy.Durability.TransientLocal, Policy.History.KeepLast(1))
    return Qos(rel, Policy.Durability.Volatile, Policy.History.KeepAll)


def reader_qos(reliable=True):
    from cyclonedds.core import Policy
    from cyclonedds.qos import Qos

    rel = Policy.Reliability.Reliable(1_000_000_000) if reliable else Policy.Reliability.BestEffort
    return Qos(rel, Policy.Durability.Volatile, Policy.History.KeepAll)


def wait_for_acks(writer, timeout_s):
    """True when every matched reliable reader acknowledged all of `writer`'s samples within
    `timeout_s`, False on timeout. (cyclonedds-python 11.0.1's DataWriter.wait_for_acks raises
    AttributeError on a timeout, `Exception.DDS_RETCODE_TIMEOUT`; this reads the return code.)"""
    from cyclonedds.core import DDSException

    ret = writer._wait_for_acks(writer._ref, int(timeout_s * 1e9))
    if ret == 0:
        return True
    if ret == DDSException.DDS_RETCODE_TIMEOUT:
        return False
    raise DDSException(ret, f"waiting for acks on {writer.topic.name}")


class Publisher:
    """One Cyclone writer per ROS topic, on `rt/<topic>` with the topic's DDS type."""

    def __init__(self, dp, topics):
        from cyclonedds.pub import DataWriter
        from cyclonedds.topic import Topic

        self.dp = dp
        self.writers = {}
        for topic, ros_type in topics.items():
            cls = rt.ROS_TYPES[ros_type]
            t = Topic(dp, rt.dds_topic(topic), cls)
            self.writers[topic] = DataWriter(dp, t, qos=writer_qos(topic))

    def matched(self, topic):
        return self.writers[topic].get_publication_matched_status().current_count

    def publish(self, plan, frame_period_s=0.0, ack_timeout_s=1.0):
        """Writes the plan in order; after each colour frame waits up to `ack_timeout_s` for the
        readers' acks and keeps at least `frame_period_s` between frames."""
        last = time.monotonic()
        for o in plan:
            w = self.writers[o.topic]
            w.write(o.sample())
            if o.topic == COLOR_TOPIC:
                if ack_timeout_s:
                    wait_for_acks(w, ack_timeout_s)
                now = time.monotonic()
                if now - last < frame_period_s:
                    time.sleep(frame_period_s - (now - last))
                last = time.monotonic()

    def wait_for_acks(self, timeout_s=5.0):
        """True when all writers' samples were acknowledged within `timeout_s` (each)."""
        return all([wait_for_acks(w, timeout_s) for w in self.writers.values()])


class Collector:
    """Cyclone readers drained by a background thread: name -> list of `reduce(sample)`."""

    def __init__(self, dp, spec, reliable=True):
        """spec: name -> (ros topic, ros type, reduce or None)."""
        from cyclonedds.sub import DataReader
        from cyclonedds.topic import Topic

        self.readers = {}
        self.reduce = {}
        self.samples = {}
        for name, (topic, ros_type, reduce) in spec.items():
            t = Topic(dp, rt.dds_topic(topic), rt.ROS_TYPES[ros_type])
            self.readers[name] = DataReader(dp, t, qos=reader_qos(reliable))
            self.reduce[name] = reduce or (lambda s: s)
            self.samples[name] = []
        self._stop = threading.Event()
        self._lock = threading.Lock()
        self._thread = threading.Thread(target=self._run, daemon=True)
        self.error = None

    def start(self):
        self._thread.start()
        return self

    def _run(self):
        try:
            while not self._stop.is_set():
                got = self._drain_once()
                if not got:
                    time.sleep(0.01)
            self._drain_once()
        except Exception as e:  # reported by stop()
            self.error = e

    def _drain_once(self):
        got = 0
        for name, r in self.readers.items():
            for s in r.take(N=64):
                # A writer that went away (the player ending) shows up as an InvalidSample that
                # carries only its instance state: not data.
                if type(s).__name__ == "InvalidSample":
                    continue
                got += 1
                with self._lock:
                    self.samples[name].append(self.reduce[name](s))
        return got

    def matched(self, name):
        return self.readers[name].get_subscription_matched_status().current_count

    def incompatible_qos(self, name):
        return self.readers[name].get_requested_incompatible_qos_status().total_count

    def count(self, name):
        with self._lock:
            return len(self.samples[name])

    def stop(self, drain_s=0.5):
        time.sleep(drain_s)
        self._stop.set()
        self._thread.join(timeout=10)
        if self.error:
            raise self.error
        return self.samples


def wait_until(pred, timeout_s, what, poll_s=0.05, details=None):
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if pred():
            return
        time.sleep(poll_s)
    msg = f"timed out after {timeout_s} s waiting for {what}"
    if details:
        msg += "\n" + details()
    raise AssertionError(msg)


# --- the node process ------------------------------------------------------------------------


def dds_env(domain):
    env = dict(os.environ)
    env["ROS_DOMAIN_ID"] = str(domain)
    env["ROS_LOCALHOST_ONLY"] = "1"
    env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    env.setdefault("CYCLONEDDS_URI", LOOPBACK_URI)
    return env


class Process:
    """A `rotrack` subprocess in a domain, its output in a log file; killed at close()."""

    def __init__(self, args, domain, log_path, name="rotrack"):
        self.args = [cli_path()] + [str(a) for a in args]
        self.log_path = Path(log_path)
        self.name = name
        self._log = open(self.log_path, "wb")
        self.proc = subprocess.Popen(
            self.args, cwd=REPO_ROOT, env=dds_env(domain), stdout=self._log,
            stderr=subprocess.STDOUT, start_new_session=True,
        )

    def running(self):
        return self.proc.poll() is None

    def wait(self, timeout_s):
        """The exit status; on timeout the process is killed and the test fails with its log."""
        try:
            return self.proc.wait(timeout=timeout_s)
        except subprocess.TimeoutExpired:
            self.close()
            raise AssertionError(
                f"{self.name} did not exit within {timeout_s} s: {' '.join(self.args)}\n"
                + self.log_tail()
            )

    def log_tail(self, n=60):
        try:
            self._log.flush()
            lines = self.log_path.read_text(errors="replace").splitlines()
        except OSError:
            return ""
        return f"--- last {min(n, len(lines))} lines of {self.log_path}\n" + "\n".join(lines[-n:])

    def close(self):
        if self.proc.poll() is None:
            try:
                os.killpg(self.proc.pid, signal.SIGTERM)
            except ProcessLookupError:
                pass
            try:
                self.proc.wait(timeout=3)
            except subprocess.TimeoutExpired:
                try:
                    os.killpg(self.proc.pid, signal.SIGKILL)
                except ProcessLookupError:
                    pass
                self.proc.wait(timeout=5)
        self._log.close()


def node_args(config, stats, extra=()):
    return ["ros2", "--config", config, "--stats", stats, *extra]


def read_stats(path):
    p = Path(path)
    assert p.exists(), f"the node wrote no --stats file at {p}"
    return json.loads(p.read_text())


# --- outputs -> rows ---------------------------------------------------------------------------


@dataclass
class TrackMsg:
    stamp: int
    frame_id: str
    rows: list = field(default_factory=list)  # (id, left, top, w, h, score, class_id, point)


def reduce_tracks(msg):
    rows = []
    for d in msg.detections:
        w, h = d.bbox.size_x, d.bbox.size_y
        cx, cy = d.bbox.center.position.x, d.bbox.center.position.y
        if d.results:
            hyp = d.results[0].hypothesis
            p = d.results[0].pose.pose.position
            score, cls, point = hyp.score, hyp.class_id, (p.x, p.y, p.z)
        else:
            score, cls, point = float("nan"), None, None
        rows.append((d.id, cx - w / 2.0, cy - h / 2.0, w, h, score, cls, point, d.bbox.center.theta))
    return TrackMsg(rt.stamp_ns(msg.header.stamp), msg.header.frame_id, rows)


def reduce_points(msg):
    rows = []
    for d in msg.detections:
        c = d.bbox.center
        hyp = d.results[0].hypothesis if d.results else None
        rows.append(
            (d.id, (c.position.x, c.position.y, c.position.z),
             (c.orientation.x, c.orientation.y, c.orientation.z, c.orientation.w),
             (d.bbox.size.x, d.bbox.size.y, d.bbox.size.z),
             hyp.class_id if hyp else None, hyp.score if hyp else None)
        )
    return TrackMsg(rt.stamp_ns(msg.header.stamp), msg.header.frame_id, rows)


def reduce_markers(msg):
    return [
        (m.action, m.type, m.id, m.ns, (m.pose.position.x, m.pose.position.y, m.pose.position.z),
         m.text, rt.stamp_ns(m.header.stamp), m.header.frame_id)
        for m in msg.markers
    ]


def reduce_image(msg):
    return (rt.stamp_ns(msg.header.stamp), msg.header.frame_id, msg.width, msg.height,
            msg.encoding, msg.step, len(msg.data))


# --- comparisons with readable diffs ---------------------------------------------------------


def _fmt_row(r):
    return "-" if r is None else ",".join(f"{v:.4f}" if isinstance(v, float) else str(v) for v in r)


def diff_table(title, expected, got, close):
    """expected, got: key -> tuple. Returns '' when every key is in both and close(); else a
    table of the keys that differ (at most 40)."""
    bad = []
    for k in sorted(set(expected) | set(got)):
        e, g = expected.get(k), got.get(k)
        if e is None or g is None or not close(e, g):
            bad.append(f"  {str(k):>12}  expected {_fmt_row(e):<48} got {_fmt_row(g)}")
    if not bad:
        return ""
    more = f"\n  ... and {len(bad) - 40} more" if len(bad) > 40 else ""
    return (f"{title}: {len(bad)} of {len(set(expected) | set(got))} keys differ "
            f"(expected {len(expected)}, got {len(got)})\n" + "\n".join(bad[:40]) + more)


def all_close(tol):
    return lambda a, b: len(a) == len(b) and all(abs(x - y) <= tol for x, y in zip(a, b))
