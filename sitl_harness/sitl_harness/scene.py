"""Scene file (docs/INTERFACES.md, schema fafp.scene.v1): load and validate, naming the bad field.

Unknown fields are ignored (the Rust side may add some); missing, mistyped or non-finite required
fields raise SceneError("<file>: field 'a.b[3].c' ...").
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field

import numpy as np

SCHEMA = "fafp.scene.v1"


class SceneError(ValueError):
    pass


@dataclass
class Cylinder:
    center: np.ndarray      # (2,)
    radius: float
    z_min: float
    z_max: float


@dataclass
class Box:
    center: np.ndarray      # (3,)
    half_extents: np.ndarray
    yaw: float


@dataclass
class Sphere:
    center: np.ndarray
    radius: float


@dataclass
class Scene:
    mission: str
    group: str
    episode: int
    seed: int
    dt: float
    uav_radius: float
    flight_altitude: float
    bounds_min: np.ndarray
    bounds_max: np.ndarray
    cylinders: list = field(default_factory=list)
    boxes: list = field(default_factory=list)
    spheres: list = field(default_factory=list)
    target_t0: float = 0.0
    target_dt: float = 0.2
    target_pos: np.ndarray = None      # (K, 3)
    target_vel: np.ndarray = None
    uav_start: np.ndarray = None       # (3,)
    uav_start_yaw: float = 0.0
    replans: int = 25
    k_exec: int = 4
    horizon: int = 64
    history: int = 16
    raw: dict = None

    @property
    def duration(self) -> float:
        """Episode length t_end = replans * k_exec * dt."""
        return self.replans * self.k_exec * self.dt

    @property
    def home_enu(self) -> np.ndarray:
        """The vehicle boots on the ground below uav_start: home = (x, y, 0)."""
        return np.array([self.uav_start[0], self.uav_start[1], 0.0])

    def target_at(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        """Linearly interpolated target position and velocity at rollout time t (clamped at the ends)."""
        k = (t - self.target_t0) / self.target_dt
        n = len(self.target_pos)
        k = min(max(k, 0.0), n - 1.0)
        i = min(int(math.floor(k)), n - 2) if n > 1 else 0
        a = k - i
        if n == 1:
            return self.target_pos[0].copy(), self.target_vel[0].copy()
        p = (1 - a) * self.target_pos[i] + a * self.target_pos[i + 1]
        v = (1 - a) * self.target_vel[i] + a * self.target_vel[i + 1]
        return p, v


class _Reader:
    def __init__(self, source: str):
        self.source = source

    def fail(self, path: str, what: str):
        raise SceneError(f"{self.source}: field '{path}' {what}")

    def get(self, obj, key, path):
        if not isinstance(obj, dict):
            self.fail(path, "must be an object")
        if key not in obj:
            self.fail(f"{path}.{key}".lstrip("."), "is missing")
        return obj[key]

    def num(self, obj, key, path="", *, positive=False, nonneg=False):
        full = f"{path}.{key}".lstrip(".")
        v = self.get(obj, key, path)
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
            self.fail(full, f"must be a finite number, got {v!r}")
        if positive and v <= 0:
            self.fail(full, f"must be > 0, got {v!r}")
        if nonneg and v < 0:
            self.fail(full, f"must be >= 0, got {v!r}")
        return float(v)

    def int_(self, obj, key, path="", *, positive=False):
        full = f"{path}.{key}".lstrip(".")
        v = self.get(obj, key, path)
        if isinstance(v, bool) or not isinstance(v, int):
            self.fail(full, f"must be an integer, got {v!r}")
        if positive and v <= 0:
            self.fail(full, f"must be > 0, got {v!r}")
        return v

    def vec(self, v, n, full):
        if not isinstance(v, list) or len(v) != n:
            self.fail(full, f"must be a list of {n} numbers")
        for x in v:
            if isinstance(x, bool) or not isinstance(x, (int, float)) or not math.isfinite(x):
                self.fail(full, f"must hold finite numbers, got {x!r}")
        return np.array(v, dtype=float)

    def vec_field(self, obj, key, n, path=""):
        return self.vec(self.get(obj, key, path), n, f"{path}.{key}".lstrip("."))

    def str_(self, obj, key, path=""):
        v = self.get(obj, key, path)
        if not isinstance(v, str):
            self.fail(f"{path}.{key}".lstrip("."), f"must be a string, got {v!r}")
        return v


def parse_scene(doc, source: str = "scene") -> Scene:
    r = _Reader(source)
    if not isinstance(doc, dict):
        raise SceneError(f"{source}: the scene must be a JSON object")
    schema = r.str_(doc, "schema")
    if schema != SCHEMA:
        r.fail("schema", f"must be {SCHEMA!r}, got {schema!r}")
    bounds = r.get(doc, "bounds", "")
    s = Scene(
        mission=r.str_(doc, "mission"), group=r.str_(doc, "group"), episode=r.int_(doc, "episode"),
        seed=r.int_(doc, "seed"), dt=r.num(doc, "dt", positive=True),
        uav_radius=r.num(doc, "uav_radius", positive=True),
        flight_altitude=r.num(doc, "flight_altitude", positive=True),
        bounds_min=r.vec_field(bounds, "min", 3, "bounds"), bounds_max=r.vec_field(bounds, "max", 3, "bounds"),
        raw=doc,
    )
    obstacles = r.get(doc, "obstacles", "")
    if not isinstance(obstacles, list):
        r.fail("obstacles", "must be a list")
    for i, ob in enumerate(obstacles):
        path = f"obstacles[{i}]"
        kind = r.str_(ob, "kind", path)
        if kind == "cylinder":
            c = Cylinder(r.vec_field(ob, "center", 2, path), r.num(ob, "radius", path, positive=True),
                         r.num(ob, "z_min", path), r.num(ob, "z_max", path))
            if c.z_max <= c.z_min:
                r.fail(f"{path}.z_max", "must be > z_min")
            s.cylinders.append(c)
        elif kind == "box":
            he = r.vec_field(ob, "half_extents", 3, path)
            if (he <= 0).any():
                r.fail(f"{path}.half_extents", "must be > 0")
            s.boxes.append(Box(r.vec_field(ob, "center", 3, path), he, r.num(ob, "yaw", path)))
        elif kind == "sphere":
            s.spheres.append(Sphere(r.vec_field(ob, "center", 3, path), r.num(ob, "radius", path, positive=True)))
        else:
            r.fail(f"{path}.kind", f"must be cylinder, box or sphere, got {kind!r}")

    tgt = r.get(doc, "target", "")
    s.target_t0 = r.num(tgt, "t0", "target")
    s.target_dt = r.num(tgt, "dt", "target", positive=True)
    for key in ("positions", "velocities"):
        rows = r.get(tgt, key, "target")
        if not isinstance(rows, list) or not rows:
            r.fail(f"target.{key}", "must be a non-empty list of [x, y, z]")
        arr = np.array([r.vec(row, 3, f"target.{key}[{k}]") for k, row in enumerate(rows)])
        setattr(s, "target_pos" if key == "positions" else "target_vel", arr)
    if len(s.target_pos) != len(s.target_vel):
        r.fail("target.velocities", f"must have as many rows as target.positions ({len(s.target_pos)})")
    t_last = s.target_t0 + (len(s.target_pos) - 1) * s.target_dt

    start = r.get(doc, "uav_start", "")
    s.uav_start = r.vec_field(start, "position", 3, "uav_start")
    s.uav_start_yaw = r.num(start, "yaw", "uav_start")
    roll = r.get(doc, "rollout", "")
    s.replans = r.int_(roll, "replans", "rollout", positive=True)
    s.k_exec = r.int_(roll, "k_exec", "rollout", positive=True)
    s.horizon = r.int_(roll, "horizon", "rollout", positive=True)
    s.history = r.int_(roll, "history", "rollout", positive=True)
    if t_last < s.duration:
        r.fail("target.positions", f"ends at t={t_last:.2f} s, before the episode end {s.duration:.2f} s")
    return s


def load_scene(path) -> Scene:
    try:
        with open(path, encoding="utf-8") as f:
            doc = json.load(f)
    except FileNotFoundError:
        raise SceneError(f"{path}: no such file") from None
    except json.JSONDecodeError as e:
        raise SceneError(f"{path}: not valid JSON ({e})") from None
    return parse_scene(doc, str(path))
