#!/usr/bin/env python3
"""Golden vectors for rb2-robot's rmw_zenoh conventions (robot/src/ros2/rmw.rs), from sources
other than rb2: the type hashes rosidl generated for the PyPI ROS 2 Jazzy wheels, and rmw_zenoh's
per-sample attachment as Python Zenoh's zenoh-ext serializer writes it.

    python3 -m venv ros-venv && ros-venv/bin/pip install "ros-jazzy-rclpy[fastrtps]==7.1.6" \
        ros-jazzy-sensor-msgs ros-jazzy-trajectory-msgs eclipse-zenoh==1.10.2
    ros-venv/bin/python robot/tests/golden/ros2/make_rmw.py

1. type_hashes.txt: `package/msg/Name RIHS01_...` for each message the backend speaks, read
   from the type description JSON files the wheels install under share/<package>/msg/.
2. attachment_<case>.hex: zenoh.ext.z_serialize((Int64 seq, Int64 ts_ns, [UInt8] * 16)), the
   shape rmw_zenoh_cpp's AttachmentData::serialize_to_zbytes writes (int64, int64,
   std::array<uint8_t, 16>, which zenoh-cpp serializes as a sequence).
The cases must match `ATTACHMENTS` in robot/tests/ros2_rmw.rs.
"""
import json
import pathlib
import sys

import zenoh.ext as ze

HERE = pathlib.Path(__file__).resolve().parent
SHARE = pathlib.Path(sys.prefix) / "share"

MESSAGES = ["sensor_msgs/msg/JointState", "sensor_msgs/msg/Image",
            "trajectory_msgs/msg/JointTrajectory"]

lines = []
for name in MESSAGES:
    desc = json.loads((SHARE / f"{name}.json").read_text())
    own = [h["hash_string"] for h in desc["type_hashes"] if h["type_name"] == name]
    assert len(own) == 1, name
    lines.append(f"{name} {own[0]}")
(HERE / "type_hashes.txt").write_text("\n".join(lines) + "\n")

ATTACHMENTS = {
    "first": (1, 1_766_000_000_123_456_789, bytes(range(16))),
    "negative": (-5, -1, bytes([0xFF] * 16)),
    "large": (2**63 - 1, 2**62 + 7, bytes(range(0xF0, 0x100))),
}
for case, (seq, ts, gid) in ATTACHMENTS.items():
    data = ze.z_serialize((ze.Int64(seq), ze.Int64(ts), [ze.UInt8(b) for b in gid]))
    (HERE / f"attachment_{case}.hex").write_text(data.to_bytes().hex() + "\n")
print("wrote type_hashes.txt and", len(ATTACHMENTS), "attachments")
