"""`sweep --episode-seed`: the FCITL missions with another episode seed, everything else unchanged; resuming a sweep."""
import json
import tomllib
from pathlib import Path

import pytest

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


def test_a_sweep_refuses_to_resume_into_runs_of_another_mission(tmp_path):
    from sitl_harness.sweep import SUITES, main, mission_identity, resume_conflict, run_one
    run = tmp_path / "runs" / "id_000"
    run.mkdir(parents=True)
    (run / "result.json").write_text(json.dumps({"status": "ok", "mission": "fcitl_id_forest_medium"}))
    v1 = {s: ROOT / p for s, p in SUITES["v1"].items()}
    v2 = {s: ROOT / p for s, p in SUITES["v2"].items()}
    # The same mission resumes (the finished run is returned, nothing is flown) ...
    assert run_one(ROOT, "companion", tmp_path, "ID", 0, 0, [], missions=v1)["status"] == "ok"
    # ... another one is refused with the folder and both names.
    with pytest.raises(SystemExit, match=r"fcitl_id_forest_medium \(episode seed None\), not fcitl_v2_id_forest_medium"):
        run_one(ROOT, "companion", tmp_path, "ID", 0, 0, [], missions=v2)
    # So is the same mission from another episode seed, and the sweep refuses before it flies anything.
    (run / "result.json").write_text(json.dumps({"status": "ok", "mission": "fcitl_v2_id_forest_medium", "seed": 123}))
    assert resume_conflict(run, mission_identity(v2["ID"])) is None
    reseeded = reseeded_missions(ROOT, tmp_path, 2026, SUITES["v2"])
    assert "episode seed 123), not fcitl_v2_id_forest_medium (episode seed 2026)" in resume_conflict(run, mission_identity(reseeded["ID"]))
    with pytest.raises(SystemExit, match="use another --out"):
        main(["--out", str(tmp_path), "--id", "1", "--ood", "0", "--episode-seed", "2026", "--companion", "companion"])
