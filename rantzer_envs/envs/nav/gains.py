"""The paper gain of a scene, which the envs report in ``info["gains"]`` at each reset (``NavConfig.report_gains``).

``"paper"`` is ``PAPER_GAIN_FACTOR x M m1`` (bound (6), :func:`rantzer_envs.core.bounds.paper_gain`, see
docs/theory.md, "The gain bounds"; ``0.0`` for a scene without obstacles): a core quantity of the scene,
reported so that a policy learns each row's gain at an auto-reset without asking which scene the row holds.
It is computed only when asked for: about 0.6 ms per distinct obstacle radius (about 5 ms for a default
random scene, ten times its reset); a fixed scene is computed once. The env does not choose gains: the
gain modes (``"paper"``, ``"safe"``, a factor) live with the policies (:mod:`rantzer_envs.policies.gains`),
and the env never calls the auditor.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any

import numpy as np
from numpy.typing import NDArray

from rantzer_envs.core.bounds import paper_gain
from rantzer_envs.scenes.model import NavScene

#: The gains an env can report.
GAIN_NAMES = ("paper",)


def scene_gains(scene: NavScene, names: Sequence[str]) -> dict[str, float]:
    """``{name: gain}`` for each of ``names`` (a subset of :data:`GAIN_NAMES`)."""
    out: dict[str, float] = {}
    for name in names:
        if name != "paper":
            raise ValueError(f"gain {name!r}: must be one of {GAIN_NAMES}")
        out[name] = paper_gain(scene.repulsion, scene.radii, scene.robot_radius)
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

    def batched(
        self, infos: dict[str, Any], rows: NDArray[np.intp], n: int, scene_at: Callable[[int], NavScene], fixed: bool
    ) -> dict[str, Any]:
        """A batched env's ``infos`` of ``n`` rows with ``infos["gains"]`` (and its masks) for the ``rows`` that
        started an episode (``scene_at(i)``: row ``i``'s scene); unchanged when none did or none is asked."""
        if not self.names or rows.size == 0:
            return infos
        mask = np.zeros(n, dtype=bool)
        mask[rows] = True
        gains: dict[str, Any] = {}
        for name in self.names:
            gains[name] = np.zeros(n)
            gains[f"_{name}"] = mask.copy()
        for i in rows.tolist():
            for name, value in self.gains(scene_at(i), fixed).items():
                gains[name][i] = value
        infos["gains"] = gains
        infos["_gains"] = mask
        return infos
