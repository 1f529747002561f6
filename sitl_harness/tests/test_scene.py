"""Bad scene files are refused with a message naming the field."""

import copy
import json

import pytest

from sitl_harness.scene import SceneError, load_scene, parse_scene


@pytest.fixture
def doc(fixture_scene_path):
    return json.loads(fixture_scene_path.read_text())


def test_fixture_loads(fixture_scene_path):
    s = load_scene(fixture_scene_path)
    assert len(s.cylinders) == 2 and len(s.boxes) == 1 and len(s.spheres) == 1
    assert s.duration == pytest.approx(4.0)
    p, v = s.target_at(0.1)
    assert p[0] == pytest.approx(4.1) and v[0] == 1.0


@pytest.mark.parametrize("mutate, field", [
    (lambda d: d.pop("uav_radius"), "uav_radius"),
    (lambda d: d["obstacles"][0].pop("radius"), "obstacles[0].radius"),
    (lambda d: d.__setitem__("dt", "0.2"), "dt"),
    (lambda d: d["obstacles"][2].__setitem__("kind", "cone"), "obstacles[2].kind"),
    (lambda d: d["target"]["velocities"].pop(), "target.velocities"),
    (lambda d: d["target"]["positions"][3].__setitem__(1, None), "target.positions[3]"),
    (lambda d: d["rollout"].__setitem__("replans", 0), "rollout.replans"),
    (lambda d: d.__setitem__("schema", "fafp.scene.v0"), "schema"),
    (lambda d: d["uav_start"].pop("yaw"), "uav_start.yaw"),
    (lambda d: d["bounds"].__setitem__("min", [0, 0]), "bounds.min"),
])
def test_bad_field_named(doc, mutate, field):
    bad = copy.deepcopy(doc)
    mutate(bad)
    with pytest.raises(SceneError) as e:
        parse_scene(bad, "scene.json")
    assert f"'{field}'" in str(e.value)


def test_not_json(tmp_path):
    p = tmp_path / "s.json"
    p.write_text("{nope")
    with pytest.raises(SceneError, match="not valid JSON"):
        load_scene(p)
