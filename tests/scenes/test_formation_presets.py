"""Formation presets: validity, sizes, fixed density, seeding, and name/file/spec resolution."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from rantzer_envs.scenes.formations import (
    DEFAULT_SIZES,
    FORMATION_PRESETS,
    formation_preset,
    formation_spec,
)
from rantzer_envs.scenes.io import dump, formation_to_dict
from rantzer_envs.scenes.model import FormationSpec
from rantzer_envs.scenes.presets import paper_fig2, paper_fig2_wide


def _connected(spec: FormationSpec) -> bool:
    seen = {0}
    frontier = [0]
    adj: dict[int, list[int]] = {k: [] for k in range(spec.num_robots)}
    for i, j in spec.edges:
        adj[i].append(j)
        adj[j].append(i)
    while frontier:
        v = frontier.pop()
        for w in adj[v]:
            if w not in seen:
                seen.add(w)
                frontier.append(w)
    return len(seen) == spec.num_robots


@pytest.mark.parametrize("name", FORMATION_PRESETS)
def test_every_preset_is_valid_with_repulsion_inactive_at_phi(name: str) -> None:
    spec = formation_preset(name)
    assert spec.name == name
    assert _connected(spec)
    zone = float(spec.repulsion.zone_radius(2 * spec.robot_radius))
    d = np.linalg.norm(spec.desired[:, None] - spec.desired[None], axis=2) + np.eye(spec.num_robots) * 1e9
    assert d.min() >= zone
    assert spec.sensing_range >= zone * (1 - 1e-12)
    assert spec.arena is not None
    lo, hi = np.array(spec.arena[0]), np.array(spec.arena[1])
    assert np.all(spec.desired >= lo) and np.all(spec.desired <= hi)
    # desired shape honours every offset
    e = spec.edge_array
    np.testing.assert_allclose(spec.desired[e[:, 0]] - spec.desired[e[:, 1]], spec.offset_array, atol=1e-12)


def test_paper_presets_are_the_scenes_presets() -> None:
    assert formation_preset("paper-fig2") == paper_fig2()
    assert formation_preset("paper-fig2-wide") == paper_fig2_wide()
    assert formation_preset("paper-fig2").start is not None


def test_fixed_sizes() -> None:
    assert [formation_preset(n).num_robots for n in ("square", "triangle", "hexagon")] == [4, 3, 6]
    for name, n in DEFAULT_SIZES.items():
        assert formation_preset(name).num_robots == n


@pytest.mark.parametrize("name", ["line", "grid", "random"])
def test_num_robots_scales_at_fixed_density(name: str) -> None:
    densities = []
    for n in (50, 200, 800):
        spec = formation_preset(name, num_robots=n, seed=1)
        assert spec.num_robots == n
        assert _connected(spec)
        assert spec.arena is not None
        (x0, y0), (x1, y1) = spec.arena
        extent = (x1 - x0) if name == "line" else (x1 - x0) * (y1 - y0)
        densities.append(n / extent)
    assert max(densities) / min(densities) < 1.25


def test_random_preset_is_seeded_and_bounded_in_degree() -> None:
    a = formation_preset("random", num_robots=40, seed=7)
    b = formation_preset("random", num_robots=40, seed=7)
    c = formation_preset("random", num_robots=40, seed=8)
    assert a == b
    assert a != c
    for n in range(2, 30):
        spec = formation_preset("random", num_robots=n, seed=n)
        assert _connected(spec) and spec.num_robots == n
        assert int(spec.degrees.max()) <= 8


@pytest.mark.parametrize(
    ("kwargs", "field"),
    [
        ({"name": "square", "num_robots": 5}, "num_robots"),
        ({"name": "grid", "num_robots": 1}, "num_robots"),
        ({"name": "line", "num_robots": 2.5}, "num_robots"),
        ({"name": "random", "seed": -1}, "seed"),
        ({"name": "nonesuch"}, "formation"),
    ],
)
def test_bad_preset_arguments_name_the_field(kwargs: dict[str, object], field: str) -> None:
    with pytest.raises(ValueError, match=field):
        formation_preset(**kwargs)  # type: ignore[arg-type]


def test_formation_spec_resolves_names_files_and_specs(tmp_path: Path) -> None:
    spec = formation_preset("hexagon")
    assert formation_spec(spec) is spec
    assert formation_spec("grid", num_robots=9).num_robots == 9
    path = tmp_path / "hex.yaml"
    dump(formation_to_dict(spec), path)
    loaded = formation_spec(path)
    np.testing.assert_allclose(loaded.desired, spec.desired)
    assert formation_spec(str(path)).edges == spec.edges
    with pytest.raises(ValueError, match="num_robots"):
        formation_spec(spec, num_robots=7)
    with pytest.raises(ValueError, match="formation='not-a-preset'"):
        formation_spec("not-a-preset")
    with pytest.raises(ValueError, match="formation"):
        formation_spec(3.0)  # type: ignore[arg-type]
