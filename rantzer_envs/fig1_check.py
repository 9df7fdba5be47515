"""The Figure 1 check (THEORY 7): ``python -m rantzer_envs.fig1_check`` prints m1, M m1 and two outcomes."""

from __future__ import annotations

import argparse
import sys

from rantzer_envs.audit.flows import navigation_flow
from rantzer_envs.core.bounds import gain_bound_single, m1
from rantzer_envs.core.flow import FlowOutcome
from rantzer_envs.scenes import paper_fig1


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m rantzer_envs.fig1_check", description=__doc__)
    parser.parse_args(argv)
    scene = paper_fig1()
    assert scene.start is not None
    bound = gain_bound_single(scene.repulsion, scene.radii)
    print(f"paper-fig1: m1 = {m1(scene.repulsion, scene.radii):.5f}, M*m1 = {bound:.5f}")
    for k_a in (0.02, 0.2):
        result = navigation_flow(scene, k_a, [scene.start])
        q = result.final[0]
        outcome = FlowOutcome(int(result.outcome[0])).name.lower()
        print(f"  k_a = {k_a:<5}: {outcome:<10} at ({q[0]:+.3f}, {q[1]:+.3f}), goal {scene.goal}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
