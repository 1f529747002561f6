"""JSBSim quadrotor: rotor thrusts in, true state out (PX4 local NED, origin = boot position on the ground).

The model (aircraft/sih_quadx) has no propulsion or FCS of its own; this class applies motor lag and
writes rotor forces / reaction torques into JSBSim's external_reactions properties every step.
"""

from __future__ import annotations

import contextlib
import math
import os
from dataclasses import dataclass

import numpy as np

from .frames import euler_to_dcm, euler_to_quat, wrap_pi
from .params import Airframe, Params

N_TO_LBF = 0.2248089431
NM_TO_LBFFT = 0.7375621493
FT = 0.3048
AIRCRAFT_DIR = os.path.join(os.path.dirname(__file__), "aircraft")


@dataclass
class VehicleState:
    """True vehicle state; NED position relative to the boot point, body rates FRD."""

    t: float
    pos: np.ndarray        # m, NED
    vel: np.ndarray        # m/s, NED
    euler: np.ndarray      # rad, roll pitch yaw
    rates: np.ndarray      # rad/s, body p q r
    agl: float             # m, CG height above ground minus the resting height (0 on the ground)

    @property
    def dcm(self) -> np.ndarray:
        return euler_to_dcm(*self.euler)

    @property
    def quat(self) -> np.ndarray:
        return euler_to_quat(*self.euler)


class QuadFDM:
    """One JSBSim instance of the FAFP quad, stepped at `params.physics_rate_hz`."""

    def __init__(self, params: Params | None = None, yaw_ned: float = 0.0):
        import jsbsim  # imported here so pure modules stay importable without it

        self.params = params or Params()
        self.af: Airframe = self.params.airframe
        self.dt = 1.0 / self.params.physics_rate_hz
        jsbsim.FGJSBBase().debug_lvl = 0   # no start-up banner
        with _quiet_stdout():
            fdm = jsbsim.FGFDMExec(root_dir=None)
            fdm.set_debug_level(0)
            for setter in (fdm.set_aircraft_path, fdm.set_engine_path, fdm.set_systems_path):
                setter(AIRCRAFT_DIR)
            if not fdm.load_model("sih_quadx"):
                raise RuntimeError("JSBSim could not load aircraft/sih_quadx")
            fdm.set_dt(self.dt)
            fdm["ic/lat-geod-deg"] = self.params.home_lat_deg
            fdm["ic/long-gc-deg"] = self.params.home_lon_deg
            fdm["ic/terrain-elevation-ft"] = 0.0
            fdm["ic/h-agl-ft"] = self.af.rest_agl / FT
            fdm["ic/psi-true-deg"] = math.degrees(yaw_ned) % 360.0
            fdm.run_ic()
        self.fdm = fdm
        self._lat0 = fdm["position/lat-geod-rad"]
        self._lon0 = fdm["position/long-gc-rad"]
        # WGS84 radii at the boot latitude: flat-earth local NED is accurate to mm over a scene.
        a, e2 = 6378137.0, 6.69437999014e-3
        s = math.sin(self._lat0)
        self._r_n = a * (1 - e2) / (1 - e2 * s * s) ** 1.5
        self._r_e = a / math.sqrt(1 - e2 * s * s) * math.cos(self._lat0)
        self.t = 0.0
        self.rotor_thrust = np.zeros(4)   # N, after motor lag
        self._props = [(f"external_reactions/rotor{i + 1}/magnitude",
                        f"external_reactions/yaw{i + 1}/magnitude-lbsft") for i in range(4)]
        for _ in range(50):               # settle on the feet
            self.fdm.run()

    def step(self, thrust_cmd) -> None:
        """Advance one physics step with commanded rotor thrusts (N, PX4 order)."""
        cmd = np.clip(np.asarray(thrust_cmd, dtype=float), 0.0, self.af.rotor_thrust_max)
        alpha = self.dt / (self.af.motor_tau + self.dt)
        self.rotor_thrust += alpha * (cmd - self.rotor_thrust)
        fdm = self.fdm
        for i, (fprop, mprop) in enumerate(self._props):
            thrust = float(self.rotor_thrust[i])
            fdm[fprop] = thrust * N_TO_LBF
            # Reaction torque of a CCW rotor yaws the body clockwise (+z in FRD).
            fdm[mprop] = self.af.rotor_spin[i] * self.af.rotor_km * thrust * NM_TO_LBFFT
        fdm.run()
        self.t += self.dt

    def state(self) -> VehicleState:
        f = self.fdm
        north = (f["position/lat-geod-rad"] - self._lat0) * self._r_n
        east = (f["position/long-gc-rad"] - self._lon0) * self._r_e
        agl = f["position/h-agl-ft"] * FT - self.af.rest_agl
        return VehicleState(
            t=self.t,
            pos=np.array([north, east, -agl]),
            vel=np.array([f["velocities/v-north-fps"], f["velocities/v-east-fps"],
                          f["velocities/v-down-fps"]]) * FT,
            euler=np.array([f["attitude/phi-rad"], f["attitude/theta-rad"], wrap_pi(f["attitude/psi-rad"])]),
            rates=np.array([f["velocities/p-rad_sec"], f["velocities/q-rad_sec"],
                            f["velocities/r-rad_sec"]]),
            agl=agl,
        )


@contextlib.contextmanager
def _quiet_stdout():
    """JSBSim prints a banner and 'Failed to tie property' lines from C++; hide them at load time."""
    try:
        fd = os.dup(1)
    except OSError:
        yield
        return
    with open(os.devnull, "w") as null:
        os.dup2(null.fileno(), 1)
        try:
            yield
        finally:
            _flush_c_stdio()               # C++ output is buffered: flush it while still redirected
            os.dup2(fd, 1)
            os.close(fd)


def _flush_c_stdio() -> None:
    try:
        import ctypes

        ctypes.CDLL(None).fflush(None)
    except (OSError, AttributeError):
        pass
