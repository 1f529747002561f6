"""Cross-language contract: scenes exported by the Rust `companion scene` are read by the Python
harness, and both sides agree on the geometry (the same obstacle distances, the same clear route)."""
import json
import subprocess
import tomllib
from pathlib import Path

import numpy as np
import pytest

from sitl_harness.geometry import clearance
from sitl_harness.scene import SceneError, load_scene

ROOT = Path(__file__).resolve().parents[1]
COMPANION = ROOT / "target" / "release" / "companion"


def export(mission: str, episode: int, out: Path) -> Path:
    path = out / f"{mission.replace('/', '_')}_{episode}.json"
    subprocess.run([str(COMPANION), "scene", "--mission", str(ROOT / "mission_configs" / f"{mission}.toml"),
                    "--episode", str(episode), "--out", str(path)], check=True, capture_output=True, timeout=60)
    return path


@pytest.mark.parametrize("mission", ["id_forest_medium", "ood_shape", "ood_combined", "v1/id_forest_medium", "v1/ood_shape"])
def test_harness_reads_rust_scenes_and_agrees_on_clearance(tmp_path, mission):
    path = export(mission, 0, tmp_path)
    scene = load_scene(path)
    raw = json.loads(path.read_text())
    track = np.asarray(raw["target"]["positions"], dtype=float)
    # The Rust generator guarantees the mission's target clearance along the route (v1 0.75 m,
    # v2 0.15 m); the harness's own geometry (independent numpy SDFs) must see the same.
    want = tomllib.loads((ROOT / "mission_configs" / f"{mission}.toml").read_text())["target"]["clearance"]
    clr = clearance(scene, track)
    assert clr.min() >= want - 1e-3, (clr.min(), want)
    # Surface points lie on an obstacle surface (or inside an overlapping blob lobe), never in free space.
    pts = np.asarray(raw["surface_points"][:2000], dtype=float)
    assert clearance(scene, pts).max() < 1e-3
    # Same episode, same bytes.
    (tmp_path / "again").mkdir()
    assert export(mission, 0, tmp_path / "again").read_bytes() == path.read_bytes()


def test_harness_refuses_a_scene_with_a_missing_field(tmp_path):
    path = export("id_forest_low", 1, tmp_path)
    doc = json.loads(path.read_text())
    del doc["obstacles"][0]["radius"]
    path.write_text(json.dumps(doc))
    with pytest.raises(SceneError, match=r"obstacles\[0\]\.radius"):
        load_scene(path)
