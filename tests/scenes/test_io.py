"""Scene and formation files: round trips (YAML, JSON) and key/type errors that name the field."""

from __future__ import annotations

import copy
from pathlib import Path
from typing import Any

import pytest

from rantzer_envs.scenes import (
    FormationSpec,
    NavScene,
    formation_from_dict,
    formation_to_dict,
    gap_trap,
    load_formation,
    load_nav_scene,
    nav_scene,
    nav_scene_from_dict,
    nav_scene_to_dict,
    paper_fig1,
    paper_fig1_narrow,
    paper_fig2,
    paper_fig2_wide,
)
from rantzer_envs.scenes.io import dump

NAV: dict[str, Any] = {
    "goal": [0.0, 3.0],
    "start": [0.05, -3.0],
    "robot_radius": 0.0,
    "arena": [[-4.0, -4.0], [4.0, 4.0]],
    "repulsion": {"k_r": 0.0024665, "c": 0.3, "d": 1.0},
    "obstacles": [{"center": [-1.1, 0.0], "radius": 0.5}, {"center": [0.0, 0.0], "radius": 0.5}],
}
FORMATION: dict[str, Any] = {
    "num_robots": 4,
    "robot_radius": 0.05,
    "edges": [[0, 1], [1, 2], [2, 3], [3, 0]],
    "offsets": [[-1.0, 0.0], [0.0, 1.0], [1.0, 0.0], [0.0, -1.0]],
    "sensing_range": 0.5,
    "repulsion": {"k_r": 0.001, "c": 0.05, "d": 0.2},
    "start": [[2.0, 0.0], [0.0, 2.0], [-2.0, 0.0], [0.0, -2.0]],
    "arena": [[-3.0, -3.0], [3.0, 3.0]],
}


@pytest.mark.parametrize("suffix", [".yaml", ".yml", ".json"])
@pytest.mark.parametrize("make", [paper_fig1, paper_fig1_narrow, gap_trap, lambda: nav_scene_from_dict(NAV)])
def test_nav_round_trip(tmp_path: Path, suffix: str, make: Any) -> None:
    scene = make()
    path = tmp_path / f"scene{suffix}"
    dump(nav_scene_to_dict(scene), path)
    loaded = load_nav_scene(path)
    assert loaded == scene
    assert nav_scene_to_dict(loaded) == nav_scene_to_dict(scene)
    assert (loaded.centers == scene.centers).all() and (loaded.radii == scene.radii).all()
    # the resolver accepts the path too
    assert nav_scene(str(path)) == scene
    # a second generation is byte-identical
    path2 = tmp_path / f"again{suffix}"
    dump(nav_scene_to_dict(loaded), path2)
    assert path2.read_text() == path.read_text()


@pytest.mark.parametrize("suffix", [".yaml", ".json"])
@pytest.mark.parametrize("make", [paper_fig2, paper_fig2_wide, lambda: formation_from_dict(FORMATION)])
def test_formation_round_trip(tmp_path: Path, suffix: str, make: Any) -> None:
    spec = make()
    path = tmp_path / f"formation{suffix}"
    dump(formation_to_dict(spec), path)
    loaded = load_formation(path)
    assert loaded == spec
    assert (loaded.desired == spec.desired).all()
    assert formation_to_dict(loaded) == formation_to_dict(spec)


def test_formation_by_desired_positions_equals_offsets() -> None:
    by_desired = {k: v for k, v in FORMATION.items() if k not in ("offsets", "num_robots")}
    by_desired["desired"] = [[0.0, 0.0], [1.0, 0.0], [1.0, -1.0], [0.0, -1.0]]
    spec = formation_from_dict(by_desired)
    assert spec == formation_from_dict(FORMATION)
    with pytest.raises(ValueError, match=r"offsets.*desired"):
        formation_from_dict({**by_desired, "offsets": FORMATION["offsets"]})


def test_allow_active_repulsion_round_trips(tmp_path: Path) -> None:
    data = {
        **FORMATION,
        "offsets": [[-0.3, 0.0], [0.0, 0.3], [0.3, 0.0], [0.0, -0.3]],
        "allow_active_repulsion": True,
    }
    spec = formation_from_dict(data)
    path = tmp_path / "f.yaml"
    dump(formation_to_dict(spec), path)
    assert load_formation(path).allow_active_repulsion is True


def _nav_with(path: tuple[Any, ...], value: Any, base: dict[str, Any] = NAV) -> dict[str, Any]:
    data = copy.deepcopy(base)
    target = data
    for key in path[:-1]:
        target = target[key]
    if value is _DELETE:
        del target[path[-1]]
    else:
        target[path[-1]] = value
    return data


_DELETE = object()


@pytest.mark.parametrize(
    ("path", "value", "field"),
    [
        (("colour",), "red", r"scene: unknown key.*colour"),
        (("repulsion", "k_f"), 1.0, r"repulsion: unknown key.*k_f"),
        (("obstacles", 1, "height"), 2.0, r"obstacles\[1\]: unknown key.*height"),
        (("goal",), _DELETE, r"missing.*goal"),
        (("repulsion",), _DELETE, r"missing.*repulsion"),
        (("repulsion", "d"), _DELETE, r"repulsion: missing.*'d'"),
        (("obstacles", 0, "radius"), _DELETE, r"obstacles\[0\]: missing.*radius"),
        (("goal",), ["a", 1.0], r"goal="),
        (("goal",), "0, 3", r"goal="),
        (("goal",), [0.0, 3.0, 1.0], r"goal="),
        (("goal",), [True, 3.0], r"goal="),
        (("start",), [0.0, None], r"start="),
        (("robot_radius",), "small", r"robot_radius="),
        (("robot_radius",), -0.1, r"robot_radius="),
        (("repulsion", "k_r"), "0.01", r"repulsion\.k_r="),
        (("repulsion", "c"), None, r"repulsion\.c="),
        (("obstacles", 0, "radius"), "big", r"obstacles\[0\].*radius="),
        (("obstacles", 0, "radius"), 0.0, r"obstacles\[0\].*radius="),
        (("obstacles", 1, "center"), [1.0], r"obstacles\[1\].*center="),
        (("obstacles",), {"center": [0, 0]}, r"obstacles="),
        (("obstacles",), 0, r"obstacles="),
        (("obstacles", 0), [[-1.1, 0.0], 0.5], r"obstacles\[0\]"),
        (("arena",), [[4.0, 4.0], [-4.0, -4.0]], r"arena="),
        (("arena",), [[-4.0, -4.0]], r"arena="),
        (("name",), ["a", "b"], r"name="),
    ],
)
def test_nav_file_errors_name_the_field(path: tuple[Any, ...], value: Any, field: str) -> None:
    with pytest.raises(ValueError, match=field):
        nav_scene_from_dict(_nav_with(path, value))


@pytest.mark.parametrize(
    ("path", "value", "field"),
    [
        (("speed",), 1.0, r"formation: unknown key.*speed"),
        (("repulsion", "kr"), 1.0, r"repulsion: unknown key.*kr"),
        (("edges",), _DELETE, r"missing.*edges"),
        (("sensing_range",), _DELETE, r"missing.*sensing_range"),
        (("num_robots",), _DELETE, r"num_robots"),
        (("num_robots",), "4", r"num_robots="),
        (("num_robots",), 1, r"num_robots="),
        (("robot_radius",), "r", r"robot_radius="),
        (("sensing_range",), [0.5], r"sensing_range="),
        (("offsets", 2), ["x", 0.0], r"offsets\[2\]="),
        (("offsets",), [[-1.0, 0.0]], r"offsets"),
        (("edges", 0), [0, 9], r"edges\[0\]"),
        (("edges", 0), [1, 1], r"edges\[0\]"),
        (("edges", 0), "01", r"edges\[0\]"),
        (("edges", 1), [1, 0], r"edges\[1\].*duplicate"),
        (("start",), [[2.0, 0.0]], r"start"),
        (("start", 1), [2.0, 0.01], r"start.*overlap"),
        (("allow_active_repulsion",), "yes", r"allow_active_repulsion="),
    ],
)
def test_formation_file_errors_name_the_field(path: tuple[Any, ...], value: Any, field: str) -> None:
    with pytest.raises(ValueError, match=field):
        formation_from_dict(_nav_with(path, value, FORMATION))


def test_top_level_must_be_a_mapping(tmp_path: Path) -> None:
    for text in ("", "- 1\n- 2\n", "just a string\n"):
        path = tmp_path / "bad.yaml"
        path.write_text(text)
        with pytest.raises(ValueError, match="must be a mapping"):
            load_nav_scene(path)
        with pytest.raises(ValueError, match="must be a mapping"):
            load_formation(path)


def test_unsafe_yaml_and_broken_files_are_value_errors(tmp_path: Path) -> None:
    unsafe = tmp_path / "unsafe.yaml"
    unsafe.write_text("goal: !!python/object/apply:os.getcwd []\n")
    with pytest.raises(ValueError, match="not valid YAML"):
        load_nav_scene(unsafe)
    broken = tmp_path / "broken.json"
    broken.write_text("{goal: [0, 3]")
    with pytest.raises(ValueError, match="not valid YAML/JSON"):
        load_nav_scene(broken)
    with pytest.raises(ValueError, match="cannot be read"):
        load_nav_scene(tmp_path / "missing.yaml")
    with pytest.raises(ValueError, match="scene="):
        nav_scene("no-such-preset")


def test_loaded_errors_name_the_file(tmp_path: Path) -> None:
    path = tmp_path / "scene.yaml"
    dump(_nav_with(("repulsion", "c"), 0.1), path)  # c/d = 0.1 < 1/6
    with pytest.raises(ValueError, match=r"scene\.yaml.*repulsion\.c="):
        load_nav_scene(path)


def test_types_are_frozen() -> None:
    scene = paper_fig1()
    with pytest.raises(AttributeError):
        scene.goal = (1.0, 1.0)  # type: ignore[misc]
    with pytest.raises(ValueError):
        scene.centers[0, 0] = 5.0  # read-only array
    spec = paper_fig2()
    with pytest.raises(AttributeError):
        spec.num_robots = 5  # type: ignore[misc]
    with pytest.raises(ValueError):
        spec.desired[0, 0] = 1.0
    assert isinstance(scene, NavScene) and isinstance(spec, FormationSpec)


def test_scenes_pickle_and_copy() -> None:
    import pickle

    for obj in (paper_fig1(), gap_trap(), paper_fig2(), formation_from_dict(FORMATION)):
        again = pickle.loads(pickle.dumps(obj))
        assert again == obj and copy.deepcopy(obj) == obj
    scene = pickle.loads(pickle.dumps(paper_fig1()))
    assert scene.centers.shape == (3, 2) and scene.repulsion.value(0.5) == paper_fig1().repulsion.value(0.5)
