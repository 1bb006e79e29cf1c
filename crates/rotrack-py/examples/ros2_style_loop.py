"""A ROS 2-style node in plain Python: IMU and RGB-D callbacks feed rotrack, tracks and 3D points
are "published". No ROS is needed to run it: a fake driver below plays the topics.

    python crates/rotrack-py/examples/ros2_style_loop.py

With rclpy, `imu_callback` and `rgbd_callback` would be the callbacks of subscriptions to
`/camera/imu` (sensor_msgs/Imu) and synchronised `/camera/color/image_raw` +
`/camera/aligned_depth_to_color/image_raw` (sensor_msgs/Image), and `publish` a publisher.
Detections come from your detector (here: the fake driver's boxes).
"""

import math

import numpy as np

import rotrack

CONFIG = """
name = "robot"
[detector]
kind = "external"          # boxes come with each frame
[motion]
kind = "imu"               # robot motion compensation from the gyro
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
anchor = [0.5, 0.38]
"""

W, H, FX, CX, CY = 640, 480, 500.0, 320.0, 240.0


class TrackerNode:
    """What a rclpy.Node subclass would hold: one tracker, one callback per topic."""

    def __init__(self):
        self.tracker = rotrack.Tracker(
            CONFIG, frame_rate=30, size=(W, H), intrinsics=(FX, FX, CX, CY),
            imu_to_camera=np.eye(3).tolist(), imu_time_offset=0.0)

    def imu_callback(self, stamp, angular_velocity, linear_acceleration):
        self.tracker.push_imu(stamp, angular_velocity, linear_acceleration)

    def rgbd_callback(self, stamp, color, depth, boxes):
        tracks = self.tracker.update(boxes, image=color, depth=depth, timestamp=stamp)
        self.publish(stamp, tracks, self.tracker.points())

    def publish(self, stamp, tracks, points):
        if round(stamp * 30) % 15 == 0:
            where = ", ".join(
                f"id {i}: ({x:+.2f}, {y:+.2f}, {z:.2f}) m [{s}]"
                for i, (x, y, z), s in zip(points["id"], points["xyz"], points["source"]))
            print(f"t={stamp:5.2f}s {len(tracks)} tracks; {where}")


def fake_driver(node, seconds=3.0):
    """Two people 2 m and 3 m away while the robot turns (yaw 0.15 rad/s): the gyro at 200 Hz,
    RGB-D frames at 30 Hz, detections shifted by the turn."""
    yaw_rate, t_imu = 0.15, 0.0
    for k in range(int(seconds * 30)):
        stamp = k / 30.0
        while t_imu <= stamp:  # the IMU runs ahead of the camera, as drivers deliver it
            node.imu_callback(t_imu, [0.0, yaw_rate, 0.0], [0.0, -9.81, 0.0])
            t_imu += 1 / 200
        shift = FX * math.tan(yaw_rate * stamp)  # image motion of a pure yaw
        depth = np.full((H, W), 6000, dtype=np.uint16)
        color = np.zeros((H, W, 3), dtype=np.uint8)
        boxes = []
        for x, z in [(200.0, 2.0), (420.0, 3.0)]:
            x1 = x - shift + 40 * stamp
            x1i = int(np.clip(x1, 0, W - 1))
            x2i = int(np.clip(x1 + 80, 0, W))
            depth[120:400, x1i:x2i] = int(z * 1000)
            color[120:400, x1i:x2i] = 180
            boxes.append([x1, 120.0, x1 + 80, 400.0, 0.9, 0])
        node.rgbd_callback(stamp, color, depth, np.array(boxes))


if __name__ == "__main__":
    fake_driver(TrackerNode())
