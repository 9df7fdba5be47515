"""The analytic controller's gains of a scene, which the envs report in ``info["gains"]`` at each reset.

``"paper"`` is ``PAPER_GAIN_FACTOR x M m1`` (bound (6), :mod:`rantzer_envs.core.bounds`, see docs/theory.md,
"The gain bounds"; ``0.0`` for a scene without obstacles); ``"safe"`` is the auditor's safe gain times
``1 + SAFE_MARGIN`` (:func:`rantzer_envs.audit.safe_policy_gain`, see docs/theory.md, "What is true"). Both
depend on the scene only. They are computed only when asked for (``NavConfig.report_gains``): the paper gain
costs about 0.6 ms per distinct obstacle radius (about 5 ms for a default random scene, ten times its reset),
the safe gain milliseconds to seconds. A fixed scene is computed once.
"""

from __future__ import annotations

from collections.abc import Sequence

from rantzer_envs.core.bounds import PAPER_GAIN_FACTOR, gain_bound_single
from rantzer_envs.scenes.model import NavScene

#: The gains an env can report, the gain modes of :class:`~rantzer_envs.policies.analytic_nav.AnalyticNavPolicy`.
GAIN_NAMES = ("paper", "safe")
#: ``"safe"`` is the auditor's safe gain times ``1 + SAFE_MARGIN``.
SAFE_MARGIN = 0.1


def paper_gain(scene: NavScene, factor: float = PAPER_GAIN_FACTOR) -> float:
    """``factor x M m1`` of ``scene`` (``0.0`` without obstacles)."""
    return factor * gain_bound_single(scene.repulsion, scene.radii, scene.robot_radius)


def safe_gain(scene: NavScene) -> float:
    """The auditor's safe gain of ``scene`` times ``1 + SAFE_MARGIN`` (imports the auditor when called)."""
    from rantzer_envs.audit.policy_gain import safe_policy_gain

    return float(safe_policy_gain(scene, margin=SAFE_MARGIN))


def scene_gains(scene: NavScene, names: Sequence[str]) -> dict[str, float]:
    """``{name: gain}`` for each of ``names`` (a subset of :data:`GAIN_NAMES`)."""
    out: dict[str, float] = {}
    for name in names:
        if name == "paper":
            out[name] = paper_gain(scene)
        elif name == "safe":
            out[name] = safe_gain(scene)
        else:
            raise ValueError(f"gain {name!r}: must be one of {GAIN_NAMES}")
    return out


class GainReporter:
    """``info["gains"]`` of the scenes an env loads: computed on request, a fixed scene once.

    Parameters
    ----------
    names : sequence of str
        ``NavConfig.report_gains``; empty: nothing is reported (and nothing computed).
    """

    def __init__(self, names: Sequence[str]) -> None:
        self.names = tuple(names)
        self._memo: tuple[NavScene, dict[str, float]] | None = None

    def __bool__(self) -> bool:
        return bool(self.names)

    def gains(self, scene: NavScene, fixed: bool) -> dict[str, float]:
        """The gains of ``scene`` (a new dict); ``fixed``: the scene recurs, keep its gains."""
        memo = self._memo
        if memo is not None and memo[0] is scene:
            return dict(memo[1])
        out = scene_gains(scene, self.names)
        if fixed:
            self._memo = (scene, out)
        return dict(out)
