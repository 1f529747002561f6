"""`python -m sitl_harness.rescore` on a run folder written the way the runner writes one."""

import json
import shutil

import numpy as np

from sitl_harness import rescore
from sitl_harness.recorder import McapLog


def test_a_run_that_sank_onto_the_ground_becomes_a_contact(tmp_path, fixture_scene_path):
    run = tmp_path / "runs" / "ood_000"
    run.mkdir(parents=True)
    shutil.copy(fixture_scene_path, run / "scene.json")
    log = McapLog(str(run / "truth.mcap"))
    # On the ground before the episode (t < 0), then level beside the target, then down to 0.1 m.
    for t, p in [(-2.0, [2.0, -2.0, 0.0]), (0.0, [2.0, -2.0, 2.5]), (2.0, [4.0, -2.0, 2.5]), (4.0, [6.0, -2.0, 0.1])]:
        log.write("/truth/uav", 100.0 + t, {"stamp": 100.0 + t, "t": t, "frame": "enu", "position": p,
                                             "velocity": [0.0, 0.0, 0.0], "yaw": 0.0})
    log.close()
    old = {"cr": 0.0, "stt@8": 1.0, "min_clearance_m": 2.0, "reference_rmse_m": 0.5, "reference_samples": 20}
    (run / "result.json").write_text(json.dumps({"status": "ok", "mission": "m", "episode": 0, "metrics": old}))
    (tmp_path / "fcitl_table.json").write_text(json.dumps({"ours": {}, "run_args": []}))
    assert rescore.main([str(tmp_path)]) == 0
    m = json.loads((run / "result.json").read_text())["metrics"]
    assert m["cr"] == 1.0 and np.isclose(m["min_clearance_m"], 0.1, atol=0.01)
    assert m["reference_rmse_m"] == 0.5, "the reference RMSE is kept"
    table = json.loads((tmp_path / "fcitl_table.json").read_text())["ours"]
    assert table["OOD"]["contact_runs"] == 1 and (tmp_path / "fcitl_table.md").exists()


def test_a_folder_without_runs_is_refused_by_name(tmp_path, capsys):
    (tmp_path / "notes.md").write_text("x")
    assert rescore.main([str(tmp_path / "notes.md")]) == 2
    assert "notes.md" in capsys.readouterr().err
