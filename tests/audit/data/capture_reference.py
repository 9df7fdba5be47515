"""Capture today's (un-clustered) auditor answers on the scenes the audit tests use."""

import json
import time

import numpy as np

from rantzer_envs.audit import safe_gain
from rantzer_envs.audit.basins import estimate_basins
from rantzer_envs.audit.critical import find_critical_points
from rantzer_envs.core.bounds import gain_bound_single
from rantzer_envs.core.profile import RepulsiveProfile
from rantzer_envs.scenes import NavScene, Obstacle, gap_trap, paper_fig1, paper_fig1_narrow, random_scene


def two_discs(a, radius, depth, robot_radius=0.0):
    return NavScene(
        goal=(0.0, -depth),
        repulsion=RepulsiveProfile(k_r=0.01, c=0.3, d=1.0),
        obstacles=(Obstacle((-a, 0.0), radius - robot_radius), Obstacle((a, 0.0), radius - robot_radius)),
        robot_radius=robot_radius,
        arena=((-3.0, -depth - 1.0), (3.0, 3.0)),
    )


def asym():
    return NavScene(
        goal=(0.5, -2.2),
        repulsion=RepulsiveProfile(k_r=0.01, c=0.3, d=1.0),
        obstacles=(Obstacle((-0.6, 0.0), 0.58), Obstacle((0.65, 0.1), 0.62)),
        arena=((-3.0, -3.0), (3.0, 3.0)),
    )


def bound(s):
    return gain_bound_single(s.repulsion, s.radii, s.robot_radius)


scenes = {"gap-trap": gap_trap(), "paper-fig1": paper_fig1(), "paper-fig1-narrow": paper_fig1_narrow(), "asym": asym()}
for p in [(0.6, 0.5999, 2.0, 0.0), (0.6, 0.55, 2.0, 0.0), (0.6, 0.45, 2.0, 0.0), (1.0, 0.98, 2.5, 0.1)]:
    scenes["two_discs" + repr(p)] = two_discs(*p)
for seed in range(13):
    scenes[f"random{seed}"] = random_scene(np.random.default_rng(seed))
for seed in (11, 4):
    scenes[f"disjoint{seed}"] = random_scene(np.random.default_rng(seed), disjoint_zones=True)
crit = {
    "gap-trap": [0.14, 1.4, 14.0, 2 * bound(gap_trap()), 10 * bound(gap_trap())],
    "paper-fig1": [0.02, 0.2],
    "paper-fig1-narrow": [0.51, 10 * bound(paper_fig1_narrow())],
    "disjoint11": [1.1 * bound(scenes["disjoint11"])],
}
for seed in range(6):
    crit[f"random{seed}"] = [0.05, 0.3, 1.0]
out = {}
for name, s in scenes.items():
    t = time.time()
    sg = safe_gain(s)
    rec = {"safe_gain": sg, "critical": {}}
    gains = list(crit.get(name, []))
    if name in ("random0", "random1", "random2"):
        gains += [0.999 * sg, 1.01 * sg]
    for k in gains:
        pts = find_critical_points(s, k)
        rec["critical"][repr(k)] = [
            {"q": list(p.q), "kind": p.kind, "is_goal": p.is_goal, "eig": list(p.eigenvalues), "phi": p.phi}
            for p in pts
        ]
    out[name] = rec
    print(name, sg, time.time() - t, flush=True)
basins = {}
for name, s, k, n in [
    ("gap-trap", gap_trap(), 2 * bound(gap_trap()), 2000),
    ("paper-fig1", paper_fig1(), 0.02, 1000),
    ("random0", scenes["random0"], 2 * bound(scenes["random0"]), 1000),
]:
    est = estimate_basins(s, k, n, seed=0)
    basins[name] = {"gain": k, "samples": n, "fraction": est.fraction, "outcome": est.outcome.tolist()}
    print("basins", name, est.fraction, flush=True)
json.dump(
    {"commit": open("/tmp/ref14/commit").read().strip(), "scenes": out, "basins": basins},
    open("/tmp/ref14/reference.json", "w"),
)
print("done")
