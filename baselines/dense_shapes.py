"""Write the dense training shapes of the team policy: ``baselines/formations/dense-*.yaml``.

Each is a random shape (:func:`~rantzer_envs.scenes.formations.random_formation`, seeds 100 + k, never the seed
of a preset) of ``N`` robots at the generic presets' scale, shrunk so that its nearest pair of robots lies
``f`` repulsion zones ``sqrt(d + 4 r_a^2)`` apart, ``f`` from 1.05 to 1.5: the regime of the ``trap-*`` presets
and of the dense formation suite (the repulsion is inactive at the shape, barely). The team policies' training
mix (``baselines/hyperparams/experimental/team-equivariant.yml``) plays them with random starts, so that it also
sees formations whose length scale ``L`` is about half the generic one. Run from the repository root::

    python baselines/dense_shapes.py
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from rantzer_envs.scenes.formations import SPACING, ZONE_RADIUS, from_positions, random_formation
from rantzer_envs.scenes.io import dump, formation_to_dict
from rantzer_envs.scenes.model import FormationSpec

HERE = Path(__file__).resolve().parent
#: (N, spacing factor f) of each dense shape.
SHAPES = ((4, 1.05), (4, 1.3), (5, 1.1), (5, 1.45), (6, 1.2), (6, 1.5), (7, 1.05), (7, 1.35), (8, 1.15), (8, 1.4))


def dense_shape(n: int, factor: float, seed: int, name: str) -> FormationSpec:
    """The random shape of ``n`` robots and ``seed``, scaled so its nearest pair is ``factor`` zones apart."""
    base = random_formation(n, seed)
    pos = np.array(base.desired)
    diff = pos[:, None, :] - pos[None, :, :]
    dist = np.sqrt((diff**2).sum(-1)) + np.eye(n) * 1e9
    scale = factor * ZONE_RADIUS / dist.min()
    return from_positions(name, pos * scale, [tuple(e) for e in base.edges], (SPACING, SPACING))


def main() -> None:
    out = HERE / "formations"
    out.mkdir(exist_ok=True)
    for k, (n, factor) in enumerate(SHAPES):
        name = f"dense-{k:02d}"
        dump(formation_to_dict(dense_shape(n, factor, 100 + k, name)), out / f"{name}.yaml")
        print(out / f"{name}.yaml")


if __name__ == "__main__":
    main()
