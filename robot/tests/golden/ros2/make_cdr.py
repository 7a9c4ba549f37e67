#!/usr/bin/env python3
"""Golden CDR vectors for rb2-robot's ROS 2 messages (robot/src/ros2/msg.rs), from rclpy.

Run with PyPI's ROS 2 Jazzy wheels (no ROS install needed):

    python3 -m venv ros-venv && ros-venv/bin/pip install "ros-jazzy-rclpy[fastrtps]==7.1.6" \
        ros-jazzy-sensor-msgs ros-jazzy-trajectory-msgs
    ros-venv/bin/python robot/tests/golden/ros2/make_cdr.py

1. Writes rclpy_<msg>.hex: rclpy's serialization of the messages below (the decoder's test
   input: rclpy leaves non-zero padding and may add trailing bytes, which a decoder must
   ignore).
2. Reads rust_<msg>.hex (rb2's own encoding of the same messages, written by
   `RB2_BLESS_ROS2=1 cargo test -p rb2-robot ros2`) and checks that rclpy deserializes each
   to exactly these values: the encoder's independent check. Exits 1 on any mismatch.
The values must match `expected_*` in robot/tests/ros2_cdr.rs.
"""
import pathlib
import sys

from rclpy.serialization import deserialize_message, serialize_message
from sensor_msgs.msg import Image, JointState
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

HERE = pathlib.Path(__file__).resolve().parent


def joint_state():
    m = JointState()
    m.header.stamp.sec = 12
    m.header.stamp.nanosec = 345
    m.header.frame_id = "base"
    m.name = [f"fr3_joint{i}" for i in range(1, 8)]
    m.position = [0.125 * i - 0.5 for i in range(7)]
    m.velocity = [-0.0625 * i for i in range(7)]
    m.effort = []
    return m


def joint_trajectory():
    m = JointTrajectory()
    m.header.stamp.sec = 7
    m.header.stamp.nanosec = 1
    m.header.frame_id = ""
    m.joint_names = [f"fr3_joint{i}" for i in range(1, 8)]
    p = JointTrajectoryPoint()
    p.positions = [0.25 * i for i in range(7)]
    p.velocities = []
    p.accelerations = []
    p.effort = []
    p.time_from_start.sec = 0
    p.time_from_start.nanosec = 40_000_000
    m.points = [p]
    return m


def image():
    m = Image()
    m.header.stamp.sec = 3
    m.header.stamp.nanosec = 999
    m.header.frame_id = "front"
    m.height = 2
    m.width = 3
    m.encoding = "rgb8"
    m.is_bigendian = 0
    m.step = 9
    m.data = bytes(range(18))
    return m


MESSAGES = {
    "joint_state": (joint_state, JointState),
    "joint_trajectory": (joint_trajectory, JointTrajectory),
    "image": (image, Image),
}

ok = True
for name, (make, cls) in MESSAGES.items():
    (HERE / f"rclpy_{name}.hex").write_text(serialize_message(make()).hex() + "\n")
    rust = HERE / f"rust_{name}.hex"
    if rust.exists():
        back = deserialize_message(bytes.fromhex(rust.read_text().strip()), cls)
        same = back == make()
        ok &= same
        print(f"{name}: rclpy reads rb2's encoding {'as written' if same else 'DIFFERENTLY'}")
    else:
        print(f"{name}: no {rust.name} yet")
sys.exit(0 if ok else 1)
