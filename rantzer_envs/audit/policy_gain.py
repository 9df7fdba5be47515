"""The baseline gain mode ``"safe"``: ``safe_gain x (1 + margin)``."""

from __future__ import annotations

from rantzer_envs.audit.spectrum import safe_gain
from rantzer_envs.core.bounds import gain_bound_single
from rantzer_envs.scenes.model import NavScene
from rantzer_envs.validation import as_real


def safe_policy_gain(scene: NavScene, margin: float = 0.1, at_least_paper: bool = False) -> float:
    """``safe_gain(scene) x (1 + margin)``, or ``M m1`` when larger and ``at_least_paper``.

    Above ``safe_gain`` the goal is the only local minimum. When the safe gain is 0 (for instance
    with disjoint zones) every gain is safe; the result is then ``M m1`` with ``at_least_paper`` and
    otherwise the smallest positive choice we make, ``(1 + margin) x 1e-3 x M m1`` (1e-3 without
    obstacles), so that a policy still has a positive attraction.

    Raises
    ------
    ValueError
        If ``margin`` is negative or not finite.
    """
    margin = as_real(margin, "margin", minimum=0.0)
    base = safe_gain(scene)  # validates the scene
    bound = gain_bound_single(scene.repulsion, scene.radii, scene.robot_radius)
    gain = (1.0 + margin) * (base if base > 0 else 1e-3 * (bound if bound > 0 else 1.0))
    if at_least_paper:
        gain = max(gain, bound)
    return float(gain)
