"""Synthetic lidar: beam pattern per sensing profile, scan against true geometry, foxglove.PointCloud.

The sensor sits at the vehicle's true position on a level (roll/pitch-stabilised) mount facing the
vehicle's yaw. Its frame is the scene frame rotated by that yaw (x forward, y left, z up), and the
PointCloud `pose` is that sensor pose in the scene (ENU) frame; points are relative to it.
Profiles follow the paper's L2 stress test (range 8.0 -> 6.5 m, HFOV 90 -> 70 deg, 37.5 % fewer
beams, dropout 0.05 -> 0.22, more target noise).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .frames import yaw_quat_enu
from .raycast import cast


@dataclass(frozen=True)
class SensorProfile:
    name: str
    range_m: float
    hfov_deg: float
    h_beams: int
    v_beams: int
    vfov_deg: tuple          # (min, max) elevation
    dropout: float
    range_noise_m: float     # 1-sigma range noise
    target_pos_noise_m: float
    target_vel_noise_mps: float


PROFILES = {
    "nominal": SensorProfile("nominal", 8.0, 90.0, 64, 8, (-15.0, 15.0), 0.05, 0.02, 0.05, 0.05),
    # 40 x 8 = 320 beams = 37.5 % fewer than 64 x 8.
    "degraded": SensorProfile("degraded", 6.5, 70.0, 40, 8, (-15.0, 15.0), 0.22, 0.05, 0.25, 0.20),
    # L1 interface perturbations (the paper gives no magnitudes; ours, fixed): one interface at a time
    # on the nominal sensor, and a combined mild profile (run it with 100 ms observation latency).
    "l1-target-noise": SensorProfile("l1-target-noise", 8.0, 90.0, 64, 8, (-15.0, 15.0), 0.05, 0.02, 0.30, 0.30),
    "l1-cloud": SensorProfile("l1-cloud", 8.0, 90.0, 64, 8, (-15.0, 15.0), 0.30, 0.10, 0.05, 0.05),
    "l1-mild": SensorProfile("l1-mild", 8.0, 90.0, 64, 8, (-15.0, 15.0), 0.15, 0.05, 0.15, 0.15),
}


def beam_directions(profile: SensorProfile) -> np.ndarray:
    """Unit directions (N, 3) in the sensor frame."""
    half = math.radians(profile.hfov_deg) / 2
    az = np.linspace(-half, half, profile.h_beams)
    el = np.radians(np.linspace(profile.vfov_deg[0], profile.vfov_deg[1], profile.v_beams))
    a, e = np.meshgrid(az, el, indexing="xy")
    return np.column_stack([(np.cos(e) * np.cos(a)).ravel(), (np.cos(e) * np.sin(a)).ravel(), np.sin(e).ravel()])


def scan(scene, position, yaw_enu: float, profile: SensorProfile, rng: np.random.Generator) -> np.ndarray:
    """Points (K, 3) relative to the sensor pose (sensor frame) after dropout and range noise."""
    local = beam_directions(profile)
    c, s = math.cos(yaw_enu), math.sin(yaw_enu)
    world = np.column_stack([c * local[:, 0] - s * local[:, 1], s * local[:, 0] + c * local[:, 1], local[:, 2]])
    r = cast(scene, position, world, profile.range_m)
    keep = np.isfinite(r) & (rng.random(len(r)) >= profile.dropout)
    r = r[keep] + rng.normal(0.0, profile.range_noise_m, keep.sum())
    return local[keep] * np.clip(r, 0.0, profile.range_m)[:, None]


def encode_pointcloud(points, stamp: float, position, yaw_enu: float) -> bytes:
    """foxglove.PointCloud exactly per docs/INTERFACES.md (frame 'enu', stride 12, x/y/z FLOAT32)."""
    from foxglove_schemas_protobuf.PackedElementField_pb2 import PackedElementField
    from foxglove_schemas_protobuf.PointCloud_pb2 import PointCloud

    msg = PointCloud()
    sec = math.floor(stamp)
    msg.timestamp.seconds = int(sec)
    msg.timestamp.nanos = min(int(round((stamp - sec) * 1e9)), 999_999_999)
    msg.frame_id = "enu"
    msg.pose.position.x, msg.pose.position.y, msg.pose.position.z = (float(v) for v in position)
    q = yaw_quat_enu(yaw_enu)
    msg.pose.orientation.w, msg.pose.orientation.x = float(q[0]), float(q[1])
    msg.pose.orientation.y, msg.pose.orientation.z = float(q[2]), float(q[3])
    msg.point_stride = 12
    for i, name in enumerate("xyz"):
        msg.fields.add(name=name, offset=4 * i, type=PackedElementField.FLOAT32)
    msg.data = np.ascontiguousarray(points, dtype="<f4").tobytes()
    return msg.SerializeToString()


def decode_pointcloud(payload: bytes):
    """Inverse of encode_pointcloud, for tests and monitors: (stamp, position, quat wxyz, points)."""
    from foxglove_schemas_protobuf.PointCloud_pb2 import PointCloud

    msg = PointCloud()
    msg.ParseFromString(payload)
    pts = np.frombuffer(msg.data, dtype="<f4").reshape(-1, msg.point_stride // 4)[:, :3]
    p, o = msg.pose.position, msg.pose.orientation
    return (msg.timestamp.seconds + msg.timestamp.nanos * 1e-9, np.array([p.x, p.y, p.z]),
            np.array([o.w, o.x, o.y, o.z]), pts)
