"""The one gain choice of the analytic navigation controller (``rantzer_envs.policies.gains``)."""

from __future__ import annotations

import numpy as np
import pytest

from rantzer_envs.audit import safe_gain
from rantzer_envs.core.bounds import gain_bound_single, paper_gain
from rantzer_envs.policies.gains import safe_policy_gain, scene_gain
from rantzer_envs.scenes import gap_trap, paper_fig1, random_scene


def test_safe_policy_gain() -> None:
    scene = gap_trap()
    sg = safe_gain(scene)
    assert safe_policy_gain(scene) == pytest.approx(1.1 * sg)
    assert safe_policy_gain(scene, margin=0.0) == pytest.approx(sg)
    assert safe_policy_gain(scene, at_least_paper=True) == pytest.approx(1.1 * sg)  # sg >> M m1 here
    disjoint = random_scene(np.random.default_rng(4), disjoint_zones=True)
    bound = gain_bound_single(disjoint.repulsion, disjoint.radii)
    assert safe_policy_gain(disjoint, at_least_paper=True) == pytest.approx(bound)
    assert 0 < safe_policy_gain(disjoint) < bound
    for margin in (-0.1, float("nan"), "0.1"):
        with pytest.raises(ValueError, match="margin"):
            safe_policy_gain(scene, margin=margin)  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="NavScene"):
        safe_policy_gain("gap-trap")  # type: ignore[arg-type]


@pytest.mark.parametrize("seed", [0, 3])
def test_known_safe_gain_and_bound_give_the_computed_gains(seed: int) -> None:
    """The bench passes the safe gains and bounds it has cached: the same gain as computing them here."""
    scene = random_scene(np.random.default_rng(seed), num_obstacles=5)
    sg = safe_gain(scene)
    bound = gain_bound_single(scene.repulsion, scene.radii, scene.robot_radius)
    assert scene_gain(scene, "safe", safe=sg, bound=bound) == scene_gain(scene, "safe")
    assert scene_gain(scene, "safe", safe=0.0) == pytest.approx(1.1e-3 * bound)
    assert scene_gain(scene, "paper", bound=bound) == scene_gain(scene, "paper")
    assert scene_gain(scene, "paper") == pytest.approx(paper_gain(scene.repulsion, scene.radii, scene.robot_radius))
    assert scene_gain(scene, "paper", 2.0) == pytest.approx(2.0 * bound)


@pytest.mark.parametrize("gain", ["fast", -1.0, 0.0, float("nan")])
def test_bad_gain_is_named(gain: object) -> None:
    with pytest.raises(ValueError, match="gain"):
        scene_gain(paper_fig1(), gain)  # type: ignore[arg-type]
