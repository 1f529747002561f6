"""`sweep --episode-seed`: the FCITL missions with another episode seed, everything else unchanged."""
from pathlib import Path

import tomllib

from sitl_harness.sweep import MISSIONS, reseeded_missions

ROOT = Path(__file__).resolve().parents[2]


def test_reseeded_missions_change_only_the_episode_seed(tmp_path):
    paths = reseeded_missions(ROOT, tmp_path, 2026)
    assert set(paths) == set(MISSIONS)
    for split, rel in MISSIONS.items():
        orig = tomllib.loads((ROOT / rel).read_text())
        new = tomllib.loads(paths[split].read_text())
        assert new["episode_seed"] == 2026 and orig["episode_seed"] != 2026
        new["episode_seed"] = orig["episode_seed"]
        assert new == orig
        assert paths[split].name == Path(rel).name  # the scene keeps the mission's name
