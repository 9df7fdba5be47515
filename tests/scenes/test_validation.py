"""Geometric validation of scenes and formations: each invalid input is a ValueError naming the field."""

from __future__ import annotations

import copy
from typing import Any

import pytest

from rantzer_envs.core.profile import RepulsiveProfile
from rantzer_envs.scenes import FormationSpec, NavScene, Obstacle, formation_from_dict, nav_scene_from_dict

PROFILE = RepulsiveProfile(k_r=0.0024665, c=0.3, d=1.0)
OBSTACLES = (Obstacle(center=(-1.1, 0.0), radius=0.5), Obstacle(center=(0.0, 0.0), radius=0.5))


def _scene(**kwargs: Any) -> NavScene:
    args: dict[str, Any] = {
        "goal": (0.0, 3.0),
        "repulsion": PROFILE,
        "obstacles": OBSTACLES,
        "start": (0.05, -3.0),
    }
    args.update(kwargs)
    return NavScene(**args)


def test_valid_scene_builds() -> None:
    scene = _scene(robot_radius=0.1, arena=((-4.0, -4.0), (4.0, 4.0)))
    assert scene.centers.shape == (2, 2) and scene.radii.shape == (2,)
    assert scene.inflated_radii.tolist() == [0.6, 0.6]


@pytest.mark.parametrize(
    "obstacles",
    [
        (Obstacle((0.0, 0.0), 0.5), Obstacle((0.9, 0.0), 0.5)),  # overlapping
        (Obstacle((0.0, 0.0), 0.5), Obstacle((1.0, 0.0), 0.5)),  # touching
        (Obstacle((0.0, 0.0), 0.5), Obstacle((0.1, 0.1), 0.1)),  # contained
    ],
)
def test_overlapping_obstacles_rejected(obstacles: tuple[Obstacle, ...]) -> None:
    with pytest.raises(ValueError, match=r"obstacles\[0\] and obstacles\[1\].*overlap"):
        _scene(obstacles=obstacles)


@pytest.mark.parametrize(
    ("goal", "which"),
    [
        ((0.0, 0.0), 1),  # at an obstacle centre
        ((-1.1, 0.3), 0),  # inside
        ((0.0, 1.0), 1),  # outside the disc (beta = 0.75) but inside the zone beta < d = 1
        ((0.0, 1.118), 1),  # just inside the zone: sqrt(d + r^2) = 1.1180...
    ],
)
def test_goal_inside_obstacle_or_zone_rejected(goal: tuple[float, float], which: int) -> None:
    inside = goal in ((0.0, 0.0), (-1.1, 0.3))
    rule = "inside obstacles" if inside else "inside the repulsion zone of obstacles"
    with pytest.raises(ValueError, match=rf"goal=.*{rule}\[{which}\]"):
        _scene(goal=goal)


def test_goal_just_outside_zone_accepted() -> None:
    assert _scene(goal=(0.0, 1.1181)).goal == (0.0, 1.1181)


def test_zone_accounts_for_robot_radius() -> None:
    with pytest.raises(ValueError, match="goal="):
        _scene(goal=(0.0, 1.2), robot_radius=0.2)  # sqrt(1 + 0.7^2) = 1.22


@pytest.mark.parametrize("start", [(0.0, 0.0), (-1.1, 0.49), (0.3, 0.3)])
def test_start_inside_obstacle_rejected(start: tuple[float, float]) -> None:
    with pytest.raises(ValueError, match=r"start=.*inside obstacles\["):
        _scene(start=start)


def test_start_inside_inflated_obstacle_rejected() -> None:
    _scene(start=(0.55, 0.0))
    with pytest.raises(ValueError, match=r"start="):
        _scene(start=(0.55, 0.0), robot_radius=0.1)


def test_goal_and_start_inside_arena() -> None:
    with pytest.raises(ValueError, match=r"goal=.*outside arena"):
        _scene(arena=((-2.0, -4.0), (2.0, 2.0)))
    with pytest.raises(ValueError, match=r"start=.*outside arena"):
        _scene(arena=((-2.0, -2.0), (2.0, 4.0)))


def test_non_numeric_constructor_arguments() -> None:
    with pytest.raises(ValueError, match="robot_radius="):
        _scene(robot_radius="0.1")
    with pytest.raises(ValueError, match="repulsion="):
        _scene(repulsion={"k_r": 1, "c": 0.3, "d": 1})
    with pytest.raises(ValueError, match=r"obstacles\[1\]="):
        _scene(obstacles=(OBSTACLES[0], ((0, 0), 0.5)))
    with pytest.raises(ValueError, match=r"obstacle\.radius="):
        Obstacle(center=(0.0, 0.0), radius=float("nan"))


# ---------------------------------------------------------------- formations

SQUARE: dict[str, Any] = {
    "num_robots": 4,
    "robot_radius": 0.05,
    "edges": [[0, 1], [1, 2], [2, 3], [3, 0]],
    "offsets": [[-1.0, 0.0], [0.0, 1.0], [1.0, 0.0], [0.0, -1.0]],
    "sensing_range": 0.5,
    "repulsion": {"k_r": 0.001, "c": 0.05, "d": 0.2},
}


def _formation(**changes: Any) -> FormationSpec:
    data = copy.deepcopy(SQUARE)
    data.update(changes)
    return formation_from_dict(data)


def test_square_desired_positions() -> None:
    spec = _formation()
    d = spec.desired
    for (i, j), c in zip(spec.edges, spec.offsets):
        assert tuple(d[i] - d[j]) == pytest.approx(c)
    assert d.mean(axis=0) == pytest.approx([0.0, 0.0])


def test_disconnected_graph_rejected() -> None:
    with pytest.raises(ValueError, match=r"edges: .*disconnected.*\[2, 3\]"):
        _formation(edges=[[0, 1], [2, 3]], offsets=[[-1.0, 0.0], [1.0, 0.0]])


def test_inconsistent_cycle_rejected_and_named() -> None:
    with pytest.raises(ValueError, match=r"offsets: .*cycle (\d -> ){4}\d.*inconsistent") as info:
        _formation(offsets=[[-1.0, 0.0], [0.0, 1.0], [1.0, 0.0], [0.0, -1.1]])
    cycle = str(info.value).split("cycle ")[1].split(" sum")[0].split(" -> ")
    assert cycle[0] == cycle[-1] and sorted(set(cycle)) == ["0", "1", "2", "3"]


def test_inconsistent_triangle_inside_a_larger_graph_names_that_triangle() -> None:
    edges = [[0, 1], [1, 2], [2, 0], [2, 3]]
    offsets = [[-1.0, 0.0], [0.0, 1.0], [1.0, -1.2], [-1.0, 0.0]]
    with pytest.raises(ValueError, match="cycle") as info:
        _formation(edges=edges, offsets=offsets)
    cycle = str(info.value).split("cycle ")[1].split(" sum")[0].split(" -> ")
    assert sorted(set(cycle)) == ["0", "1", "2"] and len(cycle) == 4


def test_colliding_desired_formation_rejected() -> None:
    with pytest.raises(ValueError, match=r"offsets: .*robots 0 and 2.*collision free"):
        _formation(offsets=[[-1.0, 0.0], [1.0, 0.0], [1.0, 0.0], [-1.0, 0.0]])


def test_paper_printed_fig2_offsets_rejected_as_colliding() -> None:
    """c_12 = c_43 = -[0.02, 0], c_14 = c_23 = [0.02, 0] (paper numbering) put robots 1 and 3 together."""
    s = 0.02
    data = {
        "num_robots": 4,
        "robot_radius": 0.001,
        "edges": [[0, 1], [3, 2], [0, 3], [1, 2]],  # c_12, c_43, c_14, c_23
        "offsets": [[-s, 0.0], [-s, 0.0], [s, 0.0], [s, 0.0]],
        "sensing_range": 0.0035,
        "repulsion": {"k_r": 1e-8, "c": (0.0035**2 - 4e-6) / 3, "d": 0.0035**2 - 4e-6},
    }
    with pytest.raises(ValueError, match=r"robots 0 and 2 at distance 0 .*collision free"):
        formation_from_dict(data)
    data["offsets"] = [[-s, 0.0], [-s, 0.0], [0.0, s], [0.0, s]]  # the corrected square
    assert formation_from_dict(data).num_robots == 4


def test_repulsion_active_at_desired_formation() -> None:
    tight = [[-0.3, 0.0], [0.0, 0.3], [0.3, 0.0], [0.0, -0.3]]  # side 0.3 < sqrt(d + 4 r_a^2) = 0.458
    with pytest.raises(ValueError, match=r"offsets: .*repulsion zone.*allow_active_repulsion"):
        _formation(offsets=tight)
    spec = _formation(offsets=tight, allow_active_repulsion=True)
    assert spec.allow_active_repulsion


def test_sensing_range_too_small() -> None:
    with pytest.raises(ValueError, match=r"sensing_range=0\.4.*sqrt\(d \+ 4 r_a\^2\)"):
        _formation(sensing_range=0.4)
    assert _formation(sensing_range=float(0.2 + 4 * 0.05**2) ** 0.5).num_robots == 4


def test_formation_constructor_rejects_bad_types() -> None:
    base = _formation()
    with pytest.raises(ValueError, match="num_robots="):
        FormationSpec(
            num_robots=True,
            robot_radius=0.05,
            edges=base.edges,
            offsets=base.offsets,
            sensing_range=0.5,
            repulsion=base.repulsion,
        )
    with pytest.raises(ValueError, match="robot_radius="):
        _formation(robot_radius=0.0)
    with pytest.raises(ValueError, match="repulsion="):
        FormationSpec(4, 0.05, base.edges, base.offsets, 0.5, repulsion=None)  # type: ignore[arg-type]


def test_nav_scene_file_geometry_errors() -> None:
    data = {
        "goal": [0.0, 0.5],
        "repulsion": {"k_r": 0.01, "c": 0.3, "d": 1.0},
        "obstacles": [{"center": [0.0, 0.0], "radius": 0.5}],
    }
    with pytest.raises(ValueError, match="goal="):
        nav_scene_from_dict(data)


def test_numpy_inputs_accepted() -> None:
    """Arrays are as good as lists for arena, points and edges (programmatic construction)."""
    import numpy as np

    scene = _scene(arena=np.array([[-4.0, -4.0], [4.0, 4.0]]), goal=np.array([0.0, 3.0]))
    assert scene.arena == ((-4.0, -4.0), (4.0, 4.0)) and scene.goal == (0.0, 3.0)
    base = _formation()
    spec = FormationSpec(
        num_robots=4,
        robot_radius=0.05,
        edges=tuple(np.array(base.edges)),
        offsets=tuple(np.array(base.offsets)),
        sensing_range=0.5,
        repulsion=base.repulsion,
    )
    assert spec == FormationSpec(4, 0.05, base.edges, base.offsets, 0.5, base.repulsion)
