"""The ROS 2-style example runs (numpy only) and prints tracks with 3D points at the depths the
fake driver renders."""

import pathlib
import re
import subprocess
import sys

EXAMPLES = pathlib.Path(__file__).resolve().parents[1] / "examples"


def test_ros2_style_loop_runs():
    out = subprocess.run([sys.executable, str(EXAMPLES / "ros2_style_loop.py")],
                         capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr
    lines = [l for l in out.stdout.splitlines() if l.startswith("t=")]
    assert len(lines) == 6
    for line in lines:
        assert "2 tracks" in line
        depths = [float(z) for z in re.findall(r", ([0-9.]+)\) m", line)]
        assert depths == [2.0, 3.0], line
