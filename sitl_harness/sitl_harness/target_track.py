"""Target observations from the scene's ground-truth track, with noise and latency (pure)."""

from __future__ import annotations

import json
import math

import numpy as np


def observe(scene, t_rollout: float, pos_noise: float, vel_noise: float, rng: np.random.Generator):
    """Noisy target (position, velocity) in the scene frame at rollout time t."""
    p, v = scene.target_at(t_rollout)
    return p + rng.normal(0.0, pos_noise, 3), v + rng.normal(0.0, vel_noise, 3)


def encode_track(stamp: float, position, velocity, target_id: int = 0) -> bytes:
    """`<prefix>/target/track` payload per docs/INTERFACES.md."""
    doc = {"stamp": float(stamp), "frame": "enu", "position": [float(x) for x in position],
           "velocity": [float(x) for x in velocity], "id": int(target_id)}
    return json.dumps(doc).encode()


def decode_track(payload: bytes) -> dict:
    """Validate a track payload as the companion does: missing or non-finite fields reject it."""
    doc = json.loads(payload)
    if doc.get("frame") != "enu":
        raise ValueError("frame must be 'enu'")
    for key, n in (("position", 3), ("velocity", 3)):
        v = doc.get(key)
        if not isinstance(v, list) or len(v) != n or not all(isinstance(x, (int, float)) and math.isfinite(x) for x in v):
            raise ValueError(f"{key} must be 3 finite numbers")
    if not isinstance(doc.get("stamp"), (int, float)) or not math.isfinite(doc["stamp"]):
        raise ValueError("stamp must be a finite number")
    return doc
