"""FAFP SITL harness: JSBSim quadrotor, PX4-compatible MAVLink autopilot, Zenoh sensors, scenario runner.

See sitl_harness/README.md and docs/INTERFACES.md (section "SITL harness <-> companion").
"""

__version__ = "0.1.0"
