"""Use rotrack.Tracker where supervision's ByteTrack is used: `sv.Detections` in and out.

    pip install supervision            # plus the rotrack wheel (README)
    python crates/rotrack-py/examples/supervision_adapter.py

`SupervisionTracker.update_with_detections(detections)` returns the tracked detections with
`tracker_id` set, like `sv.ByteTrack().update_with_detections`; each output row keeps the
`data` and `mask` of the input detection it was matched to (via rotrack's det_index).
"""

import numpy as np
import supervision as sv

import rotrack


class SupervisionTracker:
    """A drop-in for `sv.ByteTrack` backed by a rotrack config (`bytetrack`, `botsort`, a file)."""

    def __init__(self, config="bytetrack", frame_rate=30):
        self.tracker = rotrack.Tracker(config, frame_rate=frame_rate)

    def update_with_detections(self, detections: sv.Detections, image=None) -> sv.Detections:
        n = len(detections)
        dets = np.empty((n, 6), dtype=np.float64)
        dets[:, :4] = detections.xyxy
        dets[:, 4] = 1.0 if detections.confidence is None else detections.confidence
        dets[:, 5] = 0 if detections.class_id is None else detections.class_id
        tracks = self.tracker.update(dets, image=image)
        matched = tracks[tracks[:, 7] >= 0]
        index = matched[:, 7].astype(int)
        out = detections[index] if n else sv.Detections.empty()
        # The track's (Kalman) box, as sv.ByteTrack reports it.
        out.xyxy = matched[:, :4].copy()
        out.tracker_id = matched[:, 4].astype(int)
        return out


def main():
    rng = np.random.default_rng(0)
    tracker = SupervisionTracker("bytetrack")
    # Three people walking right; detections with a little noise.
    starts = np.array([[50.0, 100.0], [200.0, 120.0], [380.0, 90.0]])
    for frame in range(30):
        xy = starts + [4.0 * frame, 0.0]
        boxes = np.hstack([xy, xy + [40.0, 110.0]]) + rng.normal(0, 0.5, (3, 4))
        detections = sv.Detections(
            xyxy=boxes,
            confidence=np.full(3, 0.9),
            class_id=np.zeros(3, dtype=int),
            data={"name": np.array(["a", "b", "c"])},
        )
        tracked = tracker.update_with_detections(detections)
        if frame % 10 == 9:
            print(f"frame {frame + 1}: ids {tracked.tracker_id.tolist()} "
                  f"names {tracked.data['name'].tolist()}")


if __name__ == "__main__":
    main()
