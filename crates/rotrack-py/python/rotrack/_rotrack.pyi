"""Type stubs of the extension module ``rotrack._rotrack`` (re-exported by ``rotrack``)."""

import os
from typing import Any, Dict, List, Optional, Sequence, Tuple, Union

import numpy as np
import numpy.typing as npt

__version__: str

class RotrackError(Exception):
    """An error reported by the Rust library (bad config, bad frame, unreadable file); the
    message is the library's."""

class Tracker:
    """A multi-object tracker built from a ROTrack config, fed frame by frame.

    ``config`` is a config file path, TOML text, or a built-in config name (``"botsort"``,
    ``"bytetrack"``, ``"rotrack"``; default ``"botsort"``). A ``motfile`` detector is replaced by
    ``external``: the detections come with each :meth:`update`.

    ``size`` is the camera's ``(width, height)`` (taken from the first image when not given);
    ``intrinsics`` ``(fx, fy, cx, cy)`` are needed for 3D points and IMU motion; ``imu_to_camera``
    (3x3 rotation, ``v_cam = R v_imu``) and ``imu_time_offset`` (seconds, IMU time minus camera
    time) are needed for :meth:`push_imu`; ``depth_scale`` is metres per raw unit of uint16 depth;
    ``gyro_scale`` ``(sx, sy, sz)``, each in [0.1, 10], is the gyro scale per camera axis that
    ``rotrack calibrate`` prints (default 1), used by the ``imu`` and ``gyroflow`` motion kinds.
    """

    def __init__(
        self,
        config: Union[str, "os.PathLike[str]", None] = None,
        frame_rate: float = 30.0,
        size: Optional[Tuple[int, int]] = None,
        intrinsics: Optional[Tuple[float, float, float, float]] = None,
        imu_to_camera: Optional[Sequence[Sequence[float]]] = None,
        imu_time_offset: float = 0.0,
        depth_scale: float = 0.001,
        gyro_scale: Optional[Tuple[float, float, float]] = None,
    ) -> None: ...
    def update(
        self,
        dets: Optional[npt.NDArray[Union[np.float64, np.float32]]] = None,
        image: Optional[npt.NDArray[np.uint8]] = None,
        depth: Optional[npt.NDArray[Union[np.uint16, np.float32, np.float64]]] = None,
        timestamp: Optional[float] = None,
        points: bool = False,
    ) -> npt.NDArray[np.float64]:
        """Tracks one frame.

        ``dets``: ``(N, 6)`` float64/float32 ``x1, y1, x2, y2, score, class`` (or ``(N, 5)``,
        class 0); ``None`` runs the config's own detector. ``image``: ``(H, W, 3)`` uint8 RGB.
        ``depth``: ``(H, W)`` uint16 raw units or float metres, aligned to the image.
        ``timestamp``: seconds, increasing (default: the previous one plus ``1 / frame_rate``).

        Returns an ``(M, 8)`` float64 array, rows ``x1, y1, x2, y2, id, score, class,
        det_index`` (the box is the track's Kalman state; ``det_index`` is the row of ``dets``
        matched on this frame, -1 if none); with ``points=True`` ``(M, 14)``, each row followed
        by its 3D point ``u, v, depth, x, y, z`` (NaN where none). The GIL is released while the
        frame is processed.
        Raises ``TypeError``/``ValueError`` for bad arrays and :class:`RotrackError` for what the
        library refuses.
        """
    def reset(self) -> None:
        """Starts over: no tracks, frame count 0, ids from 1, the constructor's camera."""
    def push_imu(
        self, t: float, gyro: Sequence[float], accel: Optional[Sequence[float]] = None
    ) -> None:
        """Adds one IMU sample: time (IMU clock, increasing), gyro rad/s, accel m/s^2."""
    def points(self) -> Dict[str, Any]:
        """The last frame's 3D target points: ``id`` (M,) int64, ``uv`` (M, 2), ``depth`` (M,)
        metres, ``xyz`` (M, 3) camera-frame metres, ``sigma`` (M,) 1-sigma depth uncertainty in
        metres, ``source`` (list of M str)."""
    @property
    def frame_count(self) -> int:
        """Frames processed so far."""
    @property
    def needs_image(self) -> bool:
        """Whether :meth:`update` needs ``image`` (a stage reads colour)."""
    @property
    def name(self) -> str:
        """The config's name."""
    @staticmethod
    def builtin_configs() -> List[str]:
        """The names of the built-in configs."""

def evaluate(
    gt_dir: Union[str, "os.PathLike[str]"],
    results_dir: Union[str, "os.PathLike[str]"],
    benchmark: str = "auto",
) -> Dict[str, Any]:
    """CLEAR, Identity and HOTA per sequence and COMBINED (the data of
    ``rotrack eval --format json``): keys ``sequences``, ``combined``, ``skipped``.
    ``benchmark``: ``auto``, ``mot15``, ``mot17`` or ``mot20``."""

def simulate(
    scenario: str,
    seed: int = 1,
    out: Union[str, "os.PathLike[str]", None] = None,
    frames: Optional[int] = None,
) -> Dict[str, Any]:
    """Generates a synthetic RGB-D + IMU sequence with ground truth into ``out``
    (``rotrack sim``); ``scenario`` is a file or ``walk``, ``shaky``, ``occlusion``, ``crowd``."""

def components() -> List[Dict[str, Any]]:
    """Every registered component (``rotrack list``): ``role``, ``kind``, ``summary``,
    ``defaults`` (config key -> default value) and ``ranges`` (config key -> its stated range in
    words, e.g. ``"an odd integer in [3, 101]"``, or a string option's ``"one of a | b"``)."""

class TuneStudy:
    """The study ``rotrack tune`` runs, driven from Python (the Ray driver of
    :func:`rotrack.tune.ray`): ``next_batch`` proposes, ``tell`` records, ``finish`` writes the
    outputs."""

    def __init__(
        self,
        config: Union[str, os.PathLike],
        space: Union[str, os.PathLike],
        sequences: Sequence[Union[str, os.PathLike]],
        out: Union[str, os.PathLike],
        trials: int = 20,
        objective: str = "HOTA",
        sampler: str = "tpe",
        seed: int = 0,
        batch: int = 4,
        startup: Optional[int] = None,
        halving: Optional[int] = None,
        resume: bool = False,
        base_trial: bool = True,
    ) -> None: ...
    def next_batch(self) -> List[str]:
        """The next batch's trial specs (JSON); empty when the study is done."""
    def tell(self, result: str) -> None:
        """Records a result returned by :func:`tune_trial`."""
    @property
    def resumed(self) -> int:
        """Trials reused from an earlier run."""
    def finish(self) -> Dict[str, Any]:
        """Writes ``trials.csv``, ``best.toml``, ``report.md`` and the plots; the summary."""

def tune_trial(spec: str) -> str:
    """Runs one trial spec (JSON) here; its result as JSON (a failure is a result, not an error)."""

def tune(
    config: Union[str, os.PathLike],
    space: Union[str, os.PathLike],
    sequences: Sequence[Union[str, os.PathLike]],
    out: Union[str, os.PathLike],
    trials: int = 20,
    objective: str = "HOTA",
    sampler: str = "tpe",
    seed: int = 0,
    batch: int = 4,
    startup: Optional[int] = None,
    halving: Optional[int] = None,
    resume: bool = False,
    jobs: int = 0,
    base_trial: bool = True,
) -> Dict[str, Any]:
    """``rotrack tune`` on this machine; the summary."""

def ablation_job(
    configs: Sequence[Union[str, os.PathLike]],
    index: int,
    sequence: Union[str, os.PathLike],
    out: Union[str, os.PathLike],
    frame_rate: Optional[float] = None,
) -> Dict[str, Any]:
    """Runs one ablation job (config ``index`` on ``sequence``) into ``out/results``."""

def ablation_report(
    configs: Sequence[Union[str, os.PathLike]],
    sequences: Sequence[Union[str, os.PathLike]],
    out: Union[str, os.PathLike],
    failures: Dict[str, str] = ...,
    frame_rate: Optional[float] = None,
) -> str:
    """The report of an ablation whose jobs ran with :func:`ablation_job`; the path of report.md."""
