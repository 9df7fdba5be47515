"""The one place that chooses the gain ``k_a`` of the analytic navigation controller for a scene.

Gain modes (docs/theory.md, "The gain bounds" and "What is true"): an explicit number ``> 0``; ``"paper"`` =
``factor x M m1`` (bound (6), :func:`rantzer_envs.core.bounds.paper_gain`); ``"safe"`` = the auditor's safe
gain (:func:`rantzer_envs.audit.safe_gain`) times ``1 + margin`` (:func:`safe_policy_gain`). The policies,
the bench (which passes the safe gains and bounds it has already computed) and the scripts all call
:func:`scene_gain`; the envs only report the core's paper gain (``NavConfig.report_gains``).
"""

from __future__ import annotations

from rantzer_envs.core.bounds import PAPER_GAIN_FACTOR, gain_bound_single
from rantzer_envs.scenes.model import NavScene
from rantzer_envs.validation import as_real

Gain = float | str
#: The named gain modes of :func:`scene_gain`.
GAIN_MODES = ("paper", "safe")
#: ``"safe"`` is the auditor's safe gain times ``1 + SAFE_MARGIN``.
SAFE_MARGIN = 0.1
#: With a zero safe gain (every gain is safe), ``"safe"`` is this fraction of ``M m1`` (of 1 without obstacles).
ZERO_SAFE_FRACTION = 1e-3


def _bound(scene: NavScene, bound: float | None) -> float:
    if bound is None:
        return float(gain_bound_single(scene.repulsion, scene.radii, scene.robot_radius))
    return as_real(bound, "bound", minimum=0.0)


def safe_policy_gain(
    scene: NavScene,
    margin: float = SAFE_MARGIN,
    at_least_paper: bool = False,
    *,
    safe: float | None = None,
    bound: float | None = None,
) -> float:
    """``safe_gain(scene) x (1 + margin)``, or ``M m1`` when larger and ``at_least_paper``.

    Above the safe gain the goal is the only local minimum. When the safe gain is 0 (for instance with
    disjoint zones) every gain is safe; the result is then ``M m1`` with ``at_least_paper`` and otherwise the
    smallest positive choice we make, ``(1 + margin) x 1e-3 x M m1`` (``1e-3`` without obstacles), so that a
    policy still has a positive attraction.

    Parameters
    ----------
    scene : NavScene
    margin : float
        ``>= 0``.
    at_least_paper : bool
    safe : float, optional
        The auditor's safe gain of ``scene`` if already known (the bench caches it); None: computed.
    bound : float, optional
        ``M m1`` of ``scene`` if already known; None: computed.
    """
    margin = as_real(margin, "margin", minimum=0.0)
    if safe is None:
        from rantzer_envs.audit.spectrum import safe_gain

        safe = float(safe_gain(scene))  # validates the scene
    base = as_real(safe, "safe", minimum=0.0)
    m = _bound(scene, bound)
    gain = (1.0 + margin) * (base if base > 0 else ZERO_SAFE_FRACTION * (m if m > 0 else 1.0))
    if at_least_paper:
        gain = max(gain, m)
    return float(gain)


def scene_gain(
    scene: NavScene,
    gain: Gain,
    factor: float = PAPER_GAIN_FACTOR,
    *,
    safe: float | None = None,
    bound: float | None = None,
) -> float:
    """``k_a`` for ``scene``: ``gain`` itself (a number > 0), ``factor * M m1`` (``"paper"``) or the auditor's
    safe gain ``x (1 + SAFE_MARGIN)`` (``"safe"``, :func:`safe_policy_gain`).

    ``safe`` and ``bound``: the scene's safe gain and ``M m1`` when the caller already has them.
    """
    if isinstance(gain, str):
        if gain == "paper":
            factor = as_real(factor, "factor", minimum=0.0, strict=True)
            k_a = factor * _bound(scene, bound)
            if k_a <= 0.0:
                raise ValueError(f"gain='paper': scene {scene.name!r} has no obstacles, so M m1 = 0; give k_a")
            return float(k_a)
        if gain == "safe":
            return safe_policy_gain(scene, SAFE_MARGIN, safe=safe, bound=bound)
        raise ValueError(f"gain={gain!r}: must be a number > 0 or one of {GAIN_MODES}")
    return as_real(gain, "gain", minimum=0.0, strict=True)
