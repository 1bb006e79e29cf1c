"""ROTrack: multi-object tracking for mobile robots, in Rust.

BoT-SORT / ByteTrack trackers assembled from TOML configs, with IMU-based robot motion
compensation and occlusion-resistant 3D target points, behind boxmot's ``update`` interface::

    import numpy as np, rotrack
    tracker = rotrack.Tracker("bytetrack", frame_rate=30)
    dets = np.array([[10, 20, 60, 120, 0.9, 0]], dtype=np.float64)  # x1, y1, x2, y2, score, class
    tracks = tracker.update(dets)  # (M, 8): x1, y1, x2, y2, id, score, class, det_index

Also :func:`evaluate` (``rotrack eval``), :func:`simulate` (``rotrack sim``),
:func:`components` (``rotrack list``), :mod:`rotrack.tune` (``rotrack tune``, locally or on Ray)
and :mod:`rotrack.ablate` (``rotrack ablate`` on Ray).
"""

from ._rotrack import (
    RotrackError,
    Tracker,
    __version__,
    components,
    evaluate,
    simulate,
)

from . import ablate, tune

__all__ = [
    "RotrackError",
    "Tracker",
    "ablate",
    "components",
    "evaluate",
    "simulate",
    "tune",
    "__version__",
]
