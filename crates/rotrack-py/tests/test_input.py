"""Bad input raises a clear Python exception (never a crash); IMU, images, depth and 3D points."""

import subprocess
import sys
import threading

import numpy as np
import pytest

import rotrack

DET = np.array([[100.0, 100.0, 150.0, 220.0, 0.9, 0.0]])


def test_wrong_shape():
    t = rotrack.Tracker("bytetrack")
    with pytest.raises(ValueError, match=r"shape \(N, 6\)"):
        t.update(np.zeros((3, 4)))
    with pytest.raises(ValueError, match=r"shape \(N, 6\)"):
        t.update(np.zeros(6))
    # Nothing was tracked: the next good frame is the first.
    t.update(DET)
    assert t.frame_count == 1


def test_wrong_dtype_and_type():
    t = rotrack.Tracker()
    with pytest.raises(TypeError, match="float64 or float32.*int64"):
        t.update(DET.astype(np.int64))
    with pytest.raises(TypeError, match="numpy array"):
        t.update([[1, 2, 3, 4, 0.5, 0]])
    with pytest.raises(TypeError, match="uint8"):
        t.update(DET, image=np.zeros((4, 4, 3), dtype=np.float32))


def test_nan_and_inverted_boxes_and_bad_class():
    t = rotrack.Tracker()
    for column, value, message in [
        (2, np.nan, "detection 0: box .* not finite"),
        (0, 200.0, "inverted"),
        (4, np.inf, "score inf"),
        (5, 1.5, "class 1.5"),
    ]:
        bad = DET.copy()
        bad[0, column] = value
        with pytest.raises(ValueError, match=message):
            t.update(bad)


def test_unknown_config_kind_has_the_library_message():
    toml = '[detector]\nkind = "external"\n[associator]\nkind = "nope"\n'
    with pytest.raises(rotrack.RotrackError) as e:
        rotrack.Tracker(toml)
    msg = str(e.value)
    assert "unknown kind `nope` for associator" in msg and "registered: byte" in msg
    with pytest.raises(ValueError, match="neither a file, a built-in config"):
        rotrack.Tracker("no-such-config")
    with pytest.raises(rotrack.RotrackError):
        rotrack.Tracker("[tracker]\nkalman = 'abc'\n")
    with pytest.raises(TypeError, match="config must be"):
        rotrack.Tracker(42)
    with pytest.raises(rotrack.RotrackError, match="frame rate"):
        rotrack.Tracker("botsort", frame_rate=0)


def test_frame_errors():
    t = rotrack.Tracker()
    t.update(DET, timestamp=1.0)
    with pytest.raises(rotrack.RotrackError, match="does not come after"):
        t.update(DET, timestamp=1.0)
    # The external detector needs the caller's detections.
    with pytest.raises(rotrack.RotrackError, match="external"):
        t.update(None, timestamp=2.0)
    t.update(np.empty((0, 6)), timestamp=3.0)
    assert t.frame_count == 2


def test_image_size():
    t = rotrack.Tracker(size=(64, 48))
    with pytest.raises(ValueError, match="64x48"):
        t.update(DET, image=np.zeros((10, 10, 3), dtype=np.uint8))
    t = rotrack.Tracker()
    t.update(DET)
    with pytest.raises(ValueError, match="size=\\(width, height\\)"):
        t.update(DET, image=np.zeros((10, 10, 3), dtype=np.uint8))
    with pytest.raises(ValueError, match=r"\(H, W, 3\)"):
        rotrack.Tracker().update(DET, image=np.zeros((10, 10), dtype=np.uint8))


def test_imu_needs_extrinsics_and_order():
    t = rotrack.Tracker("botsort")
    with pytest.raises(rotrack.RotrackError, match="imu_extrinsics"):
        t.push_imu(0.0, [0.0, 0.0, 0.0])
    t = rotrack.Tracker("botsort", imu_to_camera=np.eye(3).tolist())
    t.push_imu(0.0, [0.0, 0.1, 0.0], [0.0, 0.0, 9.8])
    with pytest.raises(rotrack.RotrackError):
        t.push_imu(-1.0, [0.0, 0.1, 0.0])
    with pytest.raises(rotrack.RotrackError):
        t.push_imu(1.0, [np.nan, 0.0, 0.0])
    with pytest.raises(ValueError, match="3x3"):
        rotrack.Tracker("botsort", imu_to_camera=[[1.0, 0.0], [0.0, 1.0]])
    with pytest.raises(ValueError, match="rows 0 and 0 are not orthonormal"):
        rotrack.Tracker("botsort", imu_to_camera=(2.0 * np.eye(3)).tolist())
    with pytest.raises(ValueError, match="determinant is -1"):
        rotrack.Tracker("botsort", imu_to_camera=np.diag([1.0, 1.0, -1.0]).tolist())
    with pytest.raises(ValueError, match="gyro_scale"):
        rotrack.Tracker("botsort", imu_to_camera=np.eye(3).tolist(), gyro_scale=(1.0, 1.0, 0.05))
    t = rotrack.Tracker("botsort", imu_to_camera=np.eye(3).tolist(), gyro_scale=(0.98, 1.02, 1.0))
    t.push_imu(0.0, [0.0, 0.1, 0.0])


ROTRACK_LIVE = """
name = "live-3d"
[detector]
kind = "external"
[motion]
kind = "imu"
[associator]
kind = "byte"
[tracker]
kalman = "xywh"
[occlusion]
kind = "depth-jump"
jump_m = 0.1
[segmenter]
kind = "depth"
[locate]
anchor = [0.5, 0.5]
"""


def scene(w=320, h=240, box=(100, 60, 160, 200), z=1.5, occluder=None):
    depth = np.full((h, w), 4000, dtype=np.uint16)
    x1, y1, x2, y2 = box
    depth[y1:y2, x1:x2] = int(z * 1000)
    if occluder is not None:
        a, b, c, d = occluder
        depth[b:d, a:c] = 800
    image = np.zeros((h, w, 3), dtype=np.uint8)
    image[y1:y2, x1:x2] = 200
    return image, depth


def test_points_from_depth_and_imu():
    fx, fy, cx, cy = 300.0, 300.0, 160.0, 120.0
    t = rotrack.Tracker(ROTRACK_LIVE, frame_rate=30, intrinsics=(fx, fy, cx, cy),
                        imu_to_camera=np.eye(3).tolist())
    assert t.name == "live-3d"
    box = np.array([[100.0, 60.0, 160.0, 200.0, 0.95, 0.0]])
    sources, sigmas = [], []
    for k in range(12):
        ts = k / 30.0
        for j in range(10):  # 300 Hz gyro, no rotation
            t.push_imu(ts - 0.1 + j / 300.0 + 1e-4, [0.0, 0.0, 0.0], [0.0, -9.8, 0.0])
        occ = (110, 110, 150, 150) if k >= 8 else None
        image, depth = scene(occluder=occ)
        tracks = t.update(box, image=image, depth=depth, timestamp=ts)
        p = t.points()
        assert len(tracks) == 1 and list(p["id"]) == [int(tracks[0, 4])]
        assert p["uv"].shape == (1, 2) and p["xyz"].shape == (1, 3)
        assert p["sigma"].shape == (1,) and p["sigma"].dtype == np.float64
        sources.append(p["source"][0])
        sigmas.append(p["sigma"][0])
        if k < 8:
            # Unoccluded: the box centre at the box's depth, deprojected with the intrinsics.
            u, v = p["uv"][0]
            assert p["source"][0] == "center"
            assert p["depth"][0] == pytest.approx(1.5)
            np.testing.assert_allclose(
                p["xyz"][0], [(u - cx) / fx * 1.5, (v - cy) / fy * 1.5, 1.5], rtol=1e-9)
    # The occluder in front of the centre triggered the segmenter: the point left the centre
    # (onto the visible target, or held at the target's depth), never onto the occluder.
    assert any(s != "center" for s in sources[8:]), sources
    p = t.points()
    assert p["depth"][0] == pytest.approx(1.5, abs=0.05)
    # The stated depth uncertainty: the depth noise at 1.5 m (millimetres to a centimetre or
    # two) on a reading, never less on a held or predicted point than on the readings before.
    assert all(0.0 < s < 0.05 for s in sigmas[:8]), sigmas
    assert all(s >= min(sigmas[:8]) for s, src in zip(sigmas, sources)
               if src in ("held", "predicted")), list(zip(sources, sigmas))


def test_float_depth_in_metres_and_depth_size():
    t = rotrack.Tracker(ROTRACK_LIVE, intrinsics=(300.0, 300.0, 160.0, 120.0),
                        imu_to_camera=np.eye(3).tolist())
    _, depth = scene()
    image = np.zeros((240, 320, 3), dtype=np.uint8)
    t.update(DET, image=image, depth=depth.astype(np.float32) / 1000.0, timestamp=0.0)
    assert t.points()["depth"][0] == pytest.approx(1.5)
    with pytest.raises(rotrack.RotrackError, match="depth image is 10x10"):
        t.update(DET, image=image, depth=np.zeros((10, 10), np.uint16), timestamp=1.0)


def test_threads_share_nothing_and_agree():
    dets = [DET + np.array([[k, 0, k, 0, 0, 0]]) for k in range(200)]
    ref = rotrack.Tracker()
    expected = [ref.update(d) for d in dets]
    results = {}

    def work(i):
        t = rotrack.Tracker()
        results[i] = [t.update(d) for d in dets]

    threads = [threading.Thread(target=work, args=(i,)) for i in range(4)]
    for th in threads:
        th.start()
    for th in threads:
        th.join()
    for i in range(4):
        for a, b in zip(results[i], expected):
            np.testing.assert_array_equal(a, b)


def test_bad_input_in_a_subprocess_does_not_crash_the_interpreter():
    code = (
        "import numpy as np, rotrack\n"
        "t = rotrack.Tracker()\n"
        "for bad in [np.full((2, 6), np.nan), np.zeros((2, 7)), np.zeros((2, 6), np.int8), 'x']:\n"
        "    try:\n"
        "        t.update(bad)\n"
        "    except (TypeError, ValueError, rotrack.RotrackError):\n"
        "        pass\n"
        "print('alive')\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "alive"


def test_missing_camera_keywords_are_named():
    # The built-in `rotrack` config needs the gyro and locates in 3D: the constructor names the
    # keyword that is missing, not a sequence folder's files.
    with pytest.raises(ValueError, match=r"imu_to_camera="):
        rotrack.Tracker("rotrack")
    with pytest.raises(ValueError, match=r"intrinsics=\(fx, fy, cx, cy\)"):
        rotrack.Tracker("rotrack", imu_to_camera=np.eye(3).tolist())
    rotrack.Tracker("rotrack", imu_to_camera=np.eye(3).tolist(),
                    intrinsics=(300.0, 300.0, 160.0, 120.0))


def test_reset_starts_over():
    t = rotrack.Tracker("bytetrack")
    first = [t.update(DET + k)[:, 4].tolist() for k in range(5)]
    assert t.frame_count == 5
    t.reset()
    assert t.frame_count == 0
    again = [t.update(DET + k)[:, 4].tolist() for k in range(5)]
    assert again == first  # the same ids from 1 again, the same tracks


def test_points_joined_to_the_rows():
    fx, fy, cx, cy = 300.0, 300.0, 160.0, 120.0
    t = rotrack.Tracker(ROTRACK_LIVE, intrinsics=(fx, fy, cx, cy),
                        imu_to_camera=np.eye(3).tolist())
    box = np.array([[100.0, 60.0, 160.0, 200.0, 0.95, 0.0]])
    image, depth = scene()
    for k in range(3):
        t.push_imu(k / 30.0 - 0.016, [0.0, 0.0, 0.0])
        t.push_imu(k / 30.0 + 0.016, [0.0, 0.0, 0.0])
        rows = t.update(box, image=image, depth=depth, timestamp=k / 30.0, points=True)
    assert rows.shape == (1, 14)
    p = t.points()
    np.testing.assert_array_equal(rows[0, 8:10], p["uv"][0])
    assert rows[0, 10] == pytest.approx(1.5)
    np.testing.assert_array_equal(rows[0, 11:14], p["xyz"][0])
    # A config without [locate]: the point columns are NaN.
    rows = rotrack.Tracker("bytetrack").update(DET, points=True)
    assert rows.shape[1] == 14 and np.isnan(rows[:, 8:]).all()


def test_a_wheel_without_the_onnx_engines_says_how_to_get_them(tmp_path):
    # The default wheel leaves the engines out; a YOLOX config then fails naming the feature
    # (the model file is looked up first, so one must exist; its bytes are never read).
    if any(c["role"] == "backend" for c in rotrack.components()):
        pytest.skip("SKIP: this wheel was built with the ONNX engines (feature `engines`)")
    model = tmp_path / "m.onnx"
    model.write_bytes(b"not read")
    cfg = (
        f'name = "y"\n[detector]\nkind = "yolox"\nmodel = "{model}"\n'
        '[associator]\nkind = "byte"\n'
    )
    with pytest.raises(rotrack.RotrackError, match="--features engines"):
        rotrack.Tracker(cfg)
