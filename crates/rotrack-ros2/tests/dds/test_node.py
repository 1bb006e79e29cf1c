"""`rotrack ros2` (the RustDDS node) against Cyclone DDS: a simulated sequence published with
ROS 2's wire conventions goes in, `/rotrack/tracks`, `/rotrack/points` and `/rotrack/markers`
come out and must equal the offline `rotrack run` on the same sequence.

They SKIP (with the reason) while `$ROTRACK_CLI ros2 --help` fails, i.e. before the node exists.
Each test runs in a ROS_DOMAIN_ID of its own on loopback; the node and `rotrack ros2 play` run
with timeouts and are killed at the end.
"""

import math
import os
import time
from pathlib import Path

import pytest

import dds_harness as h
import ros2_types as rt

MISSING = h.ros2_command_missing()
pytestmark = pytest.mark.skipif(MISSING is not None, reason=f"rotrack ros2 not available: {MISSING}")

TOL = 1e-3  # run.txt and run.points.csv carry 4 decimals
MATCH_TIMEOUT_S = 30  # discovery: the node's subscriptions and publications
EXIT_TIMEOUT_S = 90  # the node's exit after the last frame (--max-frames)
SETTLE_S = 1.0  # after matching, before the first sample
ACK_TIMEOUT_S = 0.5  # after each colour frame, wait at most this for the node's acks (pacing)
NODE_INPUTS = (h.COLOR_TOPIC, h.DEPTH_TOPIC, h.COLOR_INFO_TOPIC, h.IMU_TOPIC, h.DETECTIONS_TOPIC)
OUTPUTS = {
    "tracks": (h.TRACKS_TOPIC, "vision_msgs/msg/Detection2DArray", h.reduce_tracks),
    "points": (h.POINTS_TOPIC, "vision_msgs/msg/Detection3DArray", h.reduce_points),
    "markers": (h.MARKERS_TOPIC, "visualization_msgs/msg/MarkerArray", h.reduce_markers),
}


# --- the session: Cyclone participant, the node, its outputs --------------------------------


class Session:
    """One test's DDS world: a domain, a Cyclone participant with the input writers and the
    output readers, and the node process (or processes)."""

    def __init__(self, tmp_path, seq):
        self.tmp = tmp_path
        self.seq = seq
        self.domain = h.new_domain_id()
        self.dp = h.participant(self.domain)
        self.procs = []
        self.pub = None
        self.out = None
        self.stats = tmp_path / "stats.json"

    def node(self, *extra):
        args = h.node_args(self.seq["config"], self.stats,
                           ["--no-drop", "--detections-topic", h.DETECTIONS_TOPIC,
                            "--max-frames", self.seq["frames"], "--idle-exit", 20, *extra])
        p = h.Process(args, self.domain, self.tmp / "node.log", name="rotrack ros2")
        self.procs.append(p)
        return p

    def play(self, *args):
        p = h.Process(["ros2", "play", *args], self.domain, self.tmp / "play.log",
                      name="rotrack ros2 play")
        self.procs.append(p)
        return p

    def publisher(self):
        topics = dict(self.seq["rec"].channels)
        topics[h.DETECTIONS_TOPIC] = "vision_msgs/msg/Detection2DArray"
        self.pub = h.Publisher(self.dp, topics)
        return self.pub

    def outputs(self, extra=None):
        spec = dict(OUTPUTS)
        spec.update(extra or {})
        self.out = h.Collector(self.dp, spec).start()
        return self.out

    def publish(self, plan):
        """Publishes the plan; a write that blocks past its limit (the node not acknowledging a
        reliable sample) fails the test with the node's log."""
        try:
            self.pub.publish(plan, ack_timeout_s=ACK_TIMEOUT_S)
        except Exception as e:
            pytest.fail(f"publishing the inputs failed: {e!r}\n{self.logs()}")

    def logs(self):
        return "\n".join(p.log_tail() for p in self.procs)

    def wait_matched(self, writers=(), readers=()):
        def unmatched():
            w = [t for t in writers if self.pub.matched(t) < 1]
            r = [n for n in readers if self.out.matched(n) < 1]
            return w, r

        def details():
            w, r = unmatched()
            dead = [f"{p.name} exited {p.proc.returncode}" for p in self.procs if not p.running()]
            return (f"no subscriber for our writers on {w}; no publisher for our readers on "
                    f"{[OUTPUTS[n][0] if n in OUTPUTS else n for n in r]} (domain {self.domain})"
                    + (f"; {', '.join(dead)}" if dead else "") + "\n" + self.logs())

        h.wait_until(lambda: unmatched() == ([], []), MATCH_TIMEOUT_S,
                     "the node's DDS endpoints to match ours", details=details)
        # Matching is seen from our side; give the node's side a moment to discover our writers
        # too (reliable volatile writers would resend anyway, this keeps it simple to read).
        time.sleep(SETTLE_S)

    def close(self):
        for p in self.procs:
            p.close()
        if self.out is not None:
            self.out._stop.set()


@pytest.fixture
def session(tmp_path, occ60):
    s = Session(tmp_path, occ60)
    yield s
    s.close()


# --- checks -------------------------------------------------------------------------------------


def _nan3(p):
    return p is not None and all(isinstance(v, float) and math.isnan(v) for v in p)


def _close_or_both_nan(a, b):
    if len(a) != len(b):
        return False
    for x, y in zip(a, b):
        if isinstance(x, float) and isinstance(y, float) and math.isnan(x) and math.isnan(y):
            continue
        if x is None or y is None or not abs(x - y) <= TOL:
            return False
    return True


def check_tracks(seq, tracks, stamps, frame_ids, log=""):
    """One tracks message per frame, with the frame's header; rows equal run.txt; 3D points
    equal run.points.csv (NaN when run has none)."""
    got_stamps = [m.stamp for m in tracks]
    if got_stamps != stamps:
        missing = [i + 1 for i, s in enumerate(stamps) if s not in set(got_stamps)]
        extra = [s for s in got_stamps if s not in set(stamps)]
        pytest.fail(
            f"/rotrack/tracks: {len(tracks)} messages for {len(stamps)} frames; frames without "
            f"one (1-based): {missing}; stamps not among the inputs: {extra}; in order: "
            f"{got_stamps == sorted(got_stamps)}\n{log}")
    bad_frames = [(i + 1, m.frame_id, frame_ids[i]) for i, m in enumerate(tracks)
                  if m.frame_id != frame_ids[i]]
    assert not bad_frames, f"header.frame_id differs (frame, got, input): {bad_frames[:10]}"

    frame_of = {s: i + 1 for i, s in enumerate(stamps)}
    got, got_points, other = {}, {}, []
    for m in tracks:
        f = frame_of[m.stamp]
        for (tid, left, top, w, hgt, score, cls, point, theta) in m.rows:
            try:
                key = (f, int(tid))
            except ValueError:
                other.append(f"frame {f}: id {tid!r} is not a decimal integer")
                continue
            if key in got:
                other.append(f"frame {f}: track {tid} twice")
            got[key] = (left, top, w, hgt, score)
            got_points[key] = point
            if cls != "0":
                other.append(f"frame {f} track {tid}: class_id {cls!r}, the detections said '0'")
            if theta != 0.0:
                other.append(f"frame {f} track {tid}: bbox theta {theta}")
    expected = {(r.frame, r.id): (r.left, r.top, r.w, r.h, r.score) for r in seq["run"]}
    problems = [h.diff_table("tracks (left, top, w, h, score) vs run.txt", expected, got,
                             h.all_close(TOL))]
    nan = (float("nan"),) * 3
    exp_points = {k: seq["points"].get(k, nan) for k in got}
    problems.append(h.diff_table(
        "tracks results[0].pose.pose.position vs run.points.csv (NaN: no point)",
        exp_points, {k: p if p is not None else (None,) * 3 for k, p in got_points.items()},
        _close_or_both_nan))
    problems += other[:20]
    problems = [p for p in problems if p]
    assert not problems, "\n\n".join(problems)


def check_points(seq, points, stamps, frame_ids):
    """/rotrack/points: one Detection3DArray per frame, one detection per located target at
    run.points.csv's point, orientation identity."""
    assert [m.stamp for m in points] == stamps, (
        f"/rotrack/points: {len(points)} messages for {len(stamps)} frames, or stamps differ")
    assert [m.frame_id for m in points] == frame_ids
    frame_of = {s: i + 1 for i, s in enumerate(stamps)}
    got, other = {}, []
    for m in points:
        f = frame_of[m.stamp]
        for (tid, pos, quat, size, cls, score) in m.rows:
            got[(f, int(tid))] = pos
            if quat != (0.0, 0.0, 0.0, 1.0):
                other.append(f"frame {f} track {tid}: orientation {quat}, expected w=1")
            if not all(math.isfinite(v) and v >= 0 for v in size):
                other.append(f"frame {f} track {tid}: size {size}")
            if cls != "0":
                other.append(f"frame {f} track {tid}: class_id {cls!r}")
    problems = [h.diff_table("points bbox.center.position vs run.points.csv", seq["points"], got,
                             h.all_close(TOL))] + other[:20]
    problems = [p for p in problems if p]
    assert not problems, "\n\n".join(problems)


def check_markers(seq, markers, stamps):
    """/rotrack/markers: per frame DELETEALL first, then a SPHERE (id = track id, at the point)
    and a TEXT_VIEW_FACING (the id) per located target."""
    assert len(markers) == len(stamps), (
        f"/rotrack/markers: {len(markers)} MarkerArrays for {len(stamps)} frames")
    frame_of = {s: i + 1 for i, s in enumerate(stamps)}
    got_spheres, problems = {}, []
    for i, arr in enumerate(markers):
        f = i + 1
        if not arr or arr[0][0] != rt.MARKER_DELETEALL:
            problems.append(f"MarkerArray {f}: does not start with DELETEALL: {arr[:1]}")
            continue
        texts = set()
        for (action, mtype, mid, ns, pos, text, stamp, frame_id) in arr[1:]:
            if stamp in frame_of and frame_of[stamp] != f:
                problems.append(f"MarkerArray {f}: a marker stamped as frame {frame_of[stamp]}")
            if mtype == rt.MARKER_SPHERE:
                got_spheres[(f, mid)] = pos
            elif mtype == rt.MARKER_TEXT_VIEW_FACING:
                texts.add((mid, text))
        spheres = {k[1] for k in got_spheres if k[0] == f}
        if {t for (_, t) in texts} != {f"#{i}" for i in spheres}:
            problems.append(f"MarkerArray {f}: texts {sorted(texts)} vs sphere ids {sorted(spheres)}")
    problems.insert(0, h.diff_table("marker spheres vs run.points.csv", seq["points"],
                                    got_spheres, h.all_close(TOL)))
    problems = [p for p in problems if p]
    assert not problems, "\n\n".join(problems[:20])


def check_stats(stats_path, processed, log=""):
    st = h.read_stats(stats_path)
    for key in ("frames_in", "processed", "dropped", "malformed", "latency_ms",
                "segment_requests", "segment_done"):
        assert key in st, f"--stats lacks {key!r}: {st}"
    assert st["processed"] == processed and st["dropped"] == 0, f"--stats: {st}\n{log}"
    assert st["frames_in"] >= processed, st
    lat = st["latency_ms"]
    assert 0 <= lat["p50"] <= lat["p99"] and math.isfinite(lat["p99"]), st
    assert st["segment_done"] <= st["segment_requests"], st
    return st


def frame_headers(rec):
    imgs = rec.of(h.COLOR_TOPIC)
    return ([h.header_stamp_of_cdr(m.data) for m in imgs],
            [h.frame_id_of_cdr(m.data) for m in imgs])


def check_large_samples(got, stamps, what):
    """Large (fragmented, ~1 MB) samples from RustDDS to this Python Cyclone reader: in order,
    each a real stamp, none twice, and at least 90% of them. On a loaded 2-core machine Cyclone's
    reader has lost 1 to 4 of 60 such images although both ends are reliable (the node's own
    inputs, from Cyclone to RustDDS, and the small outputs arrive complete and are checked
    exactly): a known limit of RustDDS's repair of lost fragments, reported, not hidden."""
    assert got == sorted(set(got)), f"{what}: out of order or repeated"
    assert set(got) <= set(stamps), f"{what}: stamps the recording does not have"
    assert len(got) >= 0.9 * len(stamps), f"{what}: {len(got)} of {len(stamps)}"
    if len(got) < len(stamps):
        print(f"NOTE: {what}: Cyclone received {len(got)} of {len(stamps)} large samples")


def check_all_outputs(s, samples, stamps, frame_ids):
    log = s.logs()
    check_tracks(s.seq, samples["tracks"], stamps, frame_ids, log)
    check_points(s.seq, samples["points"], stamps, frame_ids)
    check_markers(s.seq, samples["markers"], stamps)


# --- 1. tracks equal `rotrack run` ---------------------------------------------------------


def test_tracks_equal_rotrack_run(session):
    s, seq = session, session.seq
    node = s.node()  # the node first, the publisher after it
    s.outputs()
    s.publisher()
    s.wait_matched(writers=NODE_INPUTS, readers=OUTPUTS)
    plan = h.plan_inputs(seq["rec"], seq["det"])
    s.publish(plan)
    rc = node.wait(EXIT_TIMEOUT_S)
    samples = s.out.stop()
    assert rc == 0, f"the node exited {rc}\n{s.logs()}"
    stamps, frame_ids = frame_headers(seq["rec"])
    assert len(stamps) == seq["frames"]
    check_all_outputs(s, samples, stamps, frame_ids)
    check_stats(s.stats, seq["frames"], s.logs())


# --- 2. malformed inputs are counted, the node keeps going ---------------------------------


def _copy_with_stamp(out, stamp):
    """A decoded copy of a planned message with a new header stamp."""
    obj = out.sample()
    obj.header.stamp = rt.time_from_ns(stamp)
    return obj


def _insert_after(plan, pred, items):
    i = next(k for k, o in enumerate(plan) if pred(o))
    plan[i + 1:i + 1] = items


def malformed_plan(seq):
    """The good plan with: a colour image of the wrong size (320x240 vs camera_info's 640x480)
    after frame 10, one with encoding yuv422 after frame 20 (both with their depth, camera_info
    and an empty detections message at their own stamp, as a driver would send), an rgb8 image
    stamped 10 ms before frame 30 right after frame 30, and an IMU sample with a NaN angular
    velocity between two samples before frame 15. Returns (plan, what was inserted)."""
    plan = h.plan_inputs(seq["rec"], seq["det"])
    colors = [o for o in plan if o.topic == h.COLOR_TOPIC]
    by_stamp = {}
    for o in plan:
        by_stamp.setdefault((o.topic, o.stamp), o)

    def bad_frame(k, mutate, note):
        base = colors[k - 1]
        stamp = base.stamp + 10_000_000  # 10 ms after frame k, before frame k + 1
        img = _copy_with_stamp(base, stamp)
        mutate(img)
        items = []
        for topic in (h.COLOR_INFO_TOPIC, h.DEPTH_INFO_TOPIC, h.DEPTH_TOPIC):
            src = by_stamp[(topic, base.stamp)]
            items.append(h.Outgoing(stamp, topic, src.ros_type, obj=_copy_with_stamp(src, stamp)))
        items.append(h.Outgoing(stamp, h.DETECTIONS_TOPIC, "vision_msgs/msg/Detection2DArray",
                                obj=h.detections_message(stamp, img.header.frame_id, [])))
        items.append(h.Outgoing(stamp, h.COLOR_TOPIC, base.ros_type, obj=img, note=note))
        _insert_after(plan, lambda o: o is base, items)

    def small(img):
        img.width, img.height, img.step = 320, 240, 960
        img.data = img.data[:960 * 240]

    def yuv(img):
        img.encoding, img.step = "yuv422", 1280
        img.data = img.data[:1280 * 480]

    bad_frame(10, small, "wrong size")
    bad_frame(20, yuv, "encoding yuv422")

    back = colors[29]
    older = _copy_with_stamp(back, back.stamp - 10_000_000)
    _insert_after(plan, lambda o: o is back,
                  [h.Outgoing(back.stamp - 10_000_000, h.COLOR_TOPIC, back.ros_type, obj=older,
                              note="stamp going backwards")])

    f15 = colors[14].stamp
    imus = [o for o in plan if o.topic == h.IMU_TOPIC and o.stamp < f15]
    a, b = imus[-2], imus[-1]
    mid = (a.stamp + b.stamp) // 2
    imu = _copy_with_stamp(a, mid)
    imu.angular_velocity.x = float("nan")
    _insert_after(plan, lambda o: o is a,
                  [h.Outgoing(mid, h.IMU_TOPIC, a.ros_type, obj=imu, note="NaN angular velocity")])
    return plan


def test_malformed_inputs_are_counted_and_the_node_keeps_going(session):
    s, seq = session, session.seq
    s.outputs()
    s.publisher()  # the publisher first, the node after it
    node = s.node()
    s.wait_matched(writers=NODE_INPUTS, readers=OUTPUTS)
    s.publish(malformed_plan(seq))
    rc = node.wait(EXIT_TIMEOUT_S)
    samples = s.out.stop()
    assert rc == 0, f"the node exited {rc}\n{s.logs()}"
    stamps, frame_ids = frame_headers(seq["rec"])
    check_tracks(seq, samples["tracks"], stamps, frame_ids, s.logs())
    st = check_stats(s.stats, seq["frames"], s.logs())
    mal = st["malformed"]
    color = mal.get(h.COLOR_TOPIC, {})
    imu = mal.get(h.IMU_TOPIC, {})
    assert sum(color.values()) == 3 and len(color) == 3, (
        f"{h.COLOR_TOPIC}: expected 3 malformed images of 3 kinds (size, encoding, stamp "
        f"backwards), --stats malformed says {mal}")
    assert sum(imu.values()) == 1, f"{h.IMU_TOPIC}: expected 1 malformed (NaN), got {mal}"
    others = {t: k for t, k in mal.items()
              if t not in (h.COLOR_TOPIC, h.IMU_TOPIC) and sum(k.values())}
    assert not others, f"malformed counted on topics that only had good messages: {others}"


# --- 3. `rotrack ros2 play` -> node -> Cyclone ------------------------------------------------


def test_play_feeds_the_node(session):
    s, seq = session, session.seq
    node = s.node()
    s.outputs({"image": (h.COLOR_TOPIC, "sensor_msgs/msg/Image", h.reduce_image)})
    s.wait_matched(readers=OUTPUTS)
    play = s.play(seq["mcap"], "--detections", seq["det_txt"], "--detections-topic",
                  h.DETECTIONS_TOPIC, "--rate", "1", "--wait-subscribers", "10")
    rc_play = play.wait(EXIT_TIMEOUT_S)
    rc = node.wait(EXIT_TIMEOUT_S)
    samples = s.out.stop()
    assert rc_play == 0, f"rotrack ros2 play exited {rc_play}\n{s.logs()}"
    assert rc == 0, f"the node exited {rc}\n{s.logs()}"
    stamps, frame_ids = frame_headers(seq["rec"])
    check_tracks(seq, samples["tracks"], stamps, frame_ids, s.logs())
    check_points(seq, samples["points"], stamps, frame_ids)
    check_stats(s.stats, seq["frames"], s.logs())

    images = samples["image"]
    if not images and s.out.incompatible_qos("image"):
        pytest.fail("play's /camera/color/image_raw writer has QoS incompatible with a reliable "
                    "reader (ros2 bag play offers reliable)")
    check_large_samples([i[0] for i in images], stamps, "images from play")
    first = seq["rec"].decode(seq["rec"].of(h.COLOR_TOPIC)[0])
    for (stamp, frame_id, w, hgt, enc, step, n) in images:
        assert (frame_id, w, hgt, enc, step, n) == (
            first.header.frame_id, first.width, first.height, first.encoding, first.step,
            len(first.data)), f"image at {stamp}"



def test_annotated_image(session):
    """`--annotated`: one drawn rgb8 image per frame on ~/image_annotated, with the input's header;
    on frames with tracks more of it is drawn over than on frames without (the legend)."""
    s, seq = session, session.seq
    node = s.node("--annotated")
    s.outputs({"tracks": OUTPUTS["tracks"],
               "annotated": ("/rotrack/image_annotated", "sensor_msgs/msg/Image",
                             lambda m: (rt.stamp_ns(m.header.stamp), m.header.frame_id, m.width,
                                        m.height, m.encoding, bytes(m.data[::97])))})
    s.wait_matched(readers={"tracks": OUTPUTS["tracks"]})
    play = s.play(seq["mcap"], "--detections", seq["det_txt"], "--detections-topic",
                  h.DETECTIONS_TOPIC, "--rate", "1", "--wait-subscribers", "10")
    rc_play = play.wait(EXIT_TIMEOUT_S)
    rc = node.wait(EXIT_TIMEOUT_S)
    samples = s.out.stop()
    assert (rc_play, rc) == (0, 0), f"play exited {rc_play}, the node {rc}\n{s.logs()}"
    stamps, _ = frame_headers(seq["rec"])
    first = seq["rec"].decode(seq["rec"].of(h.COLOR_TOPIC)[0])

    annotated = samples["annotated"]
    check_large_samples([a[0] for a in annotated], stamps, "annotated images")
    tracked = {t.stamp: bool(t.rows) for t in samples["tracks"]}
    colours = {rt.stamp_ns(m.header.stamp): bytes(m.data[::97])
               for m in (seq["rec"].decode(r) for r in seq["rec"].of(h.COLOR_TOPIC))}
    changed = {}
    for (stamp, frame_id, w, hgt, enc, data) in annotated:
        assert (frame_id, w, hgt, enc) == (first.header.frame_id, first.width, first.height, "rgb8")
        changed[stamp] = sum(a != b for a, b in zip(data, colours[stamp]))
    # The legend is drawn on every frame; boxes, labels and tails only where there are tracks.
    legend_only = max([c for st, c in changed.items() if not tracked[st]], default=0)
    for st, c in changed.items():
        if tracked[st]:
            assert c > legend_only, (
                f"annotated image at {st}: {c} sampled pixels drawn, no more than on a frame "
                f"without tracks ({legend_only})")


# --- 5. the node's own detector: colour decoded from DDS feeds YOLOX exactly as the file does ---


@pytest.fixture(scope="session")
def occ60_yolox(occ60, tmp_path_factory):
    """occ60 with a config that runs YOLOX-Nano (the pure-Rust `native` backend, deterministic on
    any CPU) instead of taking detections, and its offline reference."""
    cache = os.environ.get("ROTRACK_MODEL_CACHE", "")
    model = Path(cache) / "yolox_nano.onnx" if cache else None
    if model is None or not model.is_file():
        why = f"no yolox_nano.onnx in ROTRACK_MODEL_CACHE ({cache or 'unset'})"
        if os.environ.get("ROTRACK_REQUIRE_SHARED") == "1":
            pytest.fail(why + " (ROTRACK_REQUIRE_SHARED=1)")
        pytest.skip(why)
    d = tmp_path_factory.mktemp("yolox")
    config = d / "rotrack-yolox.toml"
    base = (h.REPO_ROOT / "configs" / "rotrack.toml").as_posix()
    config.write_text(
        f'base = "{base}"\nname = "rotrack-yolox"\n\n[detector]\nkind = "yolox"\n'
        f'model = "{model.as_posix()}"\nclasses = ["person"]\nscore_thresh = 0.1\n\n'
        '[detector.backend]\nkind = "native"\nthreads = 2\n')
    h.run_cli(["run", "--config", config, "--sequence", occ60["mcap"], "--out", d / "run.txt"])
    seq = dict(occ60)
    seq.update(run=h.read_run_txt(d / "run.txt"), points=h.read_points_csv(d / "run.points.csv"),
               config=config)
    assert seq["run"], "YOLOX found nobody in the reference run: the comparison would be empty"
    return seq


def test_own_detector_tracks_equal_rotrack_run(tmp_path, occ60_yolox):
    s = Session(tmp_path, occ60_yolox)
    try:
        seq = s.seq
        node = h.Process(h.node_args(seq["config"], s.stats,
                                     ["--no-drop", "--max-frames", seq["frames"], "--idle-exit", 30]),
                         s.domain, s.tmp / "node.log", name="rotrack ros2")
        s.procs.append(node)
        s.outputs()
        s.publisher()
        inputs = [t for t in NODE_INPUTS if t != h.DETECTIONS_TOPIC]
        s.wait_matched(writers=inputs, readers=OUTPUTS)
        s.publish(h.plan_inputs(seq["rec"], with_detections=False))
        rc = node.wait(EXIT_TIMEOUT_S)
        samples = s.out.stop()
        assert rc == 0, f"the node exited {rc}\n{s.logs()}"
        stamps, frame_ids = frame_headers(seq["rec"])
        check_all_outputs(s, samples, stamps, frame_ids)
        check_stats(s.stats, seq["frames"], s.logs())
    finally:
        s.close()
