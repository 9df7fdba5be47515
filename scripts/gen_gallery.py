"""Regenerate the README gallery ``docs/img/*.png`` from the package's own code.

Usage: ``python scripts/gen_gallery.py [--out docs/img]``. Writes

* ``fig1.png``, ``fig2.png`` - Figures 1 and 2 of ``scripts/reproduce_paper.py``;
* ``rantzer_nav.png`` - an ``rgb_array`` frame of ``RantzerNavFig1-v0`` (paper-fig1) after an episode of
  the analytic policy at ``k_a = 0.2``, with its trail;
* ``formation.png`` - an ``rgb_array`` frame of ``formation_v0`` (``hexagon``) after the analytic
  controller (8) formed the shape;
* ``formation_v1.png`` - an ``rgb_array`` frame of ``formation_v1`` (``task="goal"``, six robots, a random shape
  and a 20-obstacle field) after the analytic policy brought the team to its goal, with the trails;
* ``audit_gap_trap.png`` - ``rantzer audit gap-trap --plot``;
* ``formation_gap.png`` - the formation auditor on ``formation_v1`` goal tasks: a random team of six through a
  gap and an obstacle field (``formation_passage_episodes``), and a line team in front of a row of gaps narrower
  than its safe passage (``gap_trap_episodes``): stalled at a certified spurious minimum at the paper gain,
  through at the safe gain.

``--only NAME`` regenerates one image.

Every image is checked to stay below :data:`MAX_BYTES`.
"""

from __future__ import annotations

import argparse
import importlib.util
import os
import shutil
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

ROOT = Path(__file__).resolve().parent.parent
MAX_BYTES = 150_000


def _save_rgb(frame: NDArray[np.uint8], path: Path, title: str) -> None:
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(4.0, 4.2), dpi=90)
    ax.imshow(frame)
    ax.set_axis_off()
    ax.set_title(title, fontsize=9)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)


def nav_frame(path: Path) -> str:
    """Run the analytic policy on RantzerNavFig1-v0 and save the last frame; returns how the episode ended."""
    import gymnasium as gym

    from rantzer_envs.policies.analytic_nav import AnalyticNavPolicy

    env = gym.make("RantzerNavFig1-v0", render_mode="rgb_array", heatmap_k_a=0.2, render_size=360)
    obs, info = env.reset(seed=0)
    policy = AnalyticNavPolicy.for_env(env, gain=0.2)
    done = False
    while not done:
        action, _ = policy.predict(obs)
        obs, _, terminated, truncated, info = env.step(action)
        done = terminated or truncated
    frame = env.render()
    env.close()
    assert isinstance(frame, np.ndarray)
    outcome = "reached the goal" if info["is_success"] else "did not reach the goal"
    _save_rgb(frame, path, f"RantzerNavFig1-v0, analytic k_a = 0.2: {outcome}")
    return outcome


def formation_frame(path: Path) -> str:
    """Run controller (8) on the hexagon preset and save the last frame; returns how the episode ended."""
    from rantzer_envs import formation_v0
    from rantzer_envs.policies.analytic_formation import AnalyticFormationPolicy

    env = formation_v0.parallel_env(formation="hexagon", render_mode="rgb_array", start="random")
    observations, infos = env.reset(seed=3)
    policy = AnalyticFormationPolicy.from_env(env)
    while env.agents:
        actions = {a: policy.predict(observations[a])[0] for a in env.agents}
        observations, _, _, _, step_infos = env.step(actions)
        infos = step_infos or infos
    frame = env.render()
    env.close()
    assert frame is not None
    first = next(iter(infos.values()))
    outcome = "formed" if first["is_success"] else "not formed"
    _save_rgb(frame, path, f"formation_v0 hexagon, controller (8): {outcome}")
    return outcome


def formation_v1_frame(path: Path) -> str:
    """Run formation_v1's analytic policy on a goal episode through an obstacle field and save the last frame
    with the robots' trails; returns how the episode ended."""
    from rantzer_envs import formation_v1
    from rantzer_envs.policies.analytic_formation import AnalyticFormationV1Policy

    env = formation_v1.parallel_env(
        formation="random", num_robots=6, shape="random", task="goal", obstacles=20, render_mode="rgb_array"
    )
    observations, infos = env.reset(seed=0)
    policy = AnalyticFormationV1Policy.from_env(env)
    trail = [env.q]
    while env.agents:
        actions = {a: policy.predict(observations[a])[0] for a in env.agents}
        observations, _, _, _, infos = env.step(actions)
        trail.append(env.q)
    frame = env.render(trail=np.array(trail[::5]))
    env.close()
    assert frame is not None
    first = next(iter(infos.values()))
    outcome = f"at the goal after {len(trail) - 1} steps" if first["is_success"] else "not at the goal"
    _save_rgb(frame, path, f"formation_v1, goal task: {outcome}")
    return outcome


def reproduce(out: Path) -> None:
    """Figures 1 and 2 through ``scripts/reproduce_paper.py``."""
    spec = importlib.util.spec_from_file_location("reproduce_paper", ROOT / "scripts" / "reproduce_paper.py")
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    with tempfile.TemporaryDirectory() as tmp:
        module.main(["--out", tmp])
        for name in ("fig1.png", "fig2.png"):
            shutil.copy(Path(tmp) / name, out / name)


def shrink(path: Path, width: int = 860, colors: int = 256) -> None:
    """Downscale a PNG to ``width`` pixels and a ``colors``-entry palette (README size, < 150 kB)."""
    from PIL import Image

    with Image.open(path) as img:
        rgb = img.convert("RGB")
    if rgb.width > width:
        rgb = rgb.resize((width, round(rgb.height * width / rgb.width)), Image.Resampling.LANCZOS)
    rgb.quantize(colors=colors, method=Image.Quantize.FASTOCTREE).save(path, optimize=True)


def audit_plot(path: Path) -> None:
    """``rantzer audit gap-trap --plot`` (its full-size figure, shrunk for the README)."""
    from rantzer_envs.cli import main as cli_main

    if cli_main(["audit", "gap-trap", "--plot", str(path)]) != 0:
        raise RuntimeError("rantzer audit gap-trap --plot failed")
    shrink(path)


def formation_gap(path: Path) -> str:
    """The formation auditor's gap figure (module docstring); returns what the flows did."""
    from rantzer_envs.audit.formation_episodes import formation_passage_episodes, gap_trap_episodes
    from rantzer_envs.audit.plot_world import plot_world_panels

    passage = formation_passage_episodes(1, seed=0, sizes=(6,))[0]
    trap = gap_trap_episodes(1, seed=0, sizes=(5,))[0]
    wp, wt = passage.world(), trap.world()
    qp, qt = np.asarray(passage.start)[None], np.asarray(trap.start)[None]
    paper = trap.paper_gain / 1.1  # bound (11)
    marks = plot_world_panels(
        [
            (wp, qp, passage.paper_gain, f"passage, N = {wp.num_robots}, k_f = 1.1 x bound (11)"),
            (wt, qt, trap.paper_gain, f"row of gaps, N = {wt.num_robots}, k_f = 1.1 x bound (11)"),
            (wt, qt, 1.1 * trap.safe_gain, f"row of gaps, k_f = {1.1 * trap.safe_gain / paper:.3g} x bound (11)"),
        ],
        path,
        dpi=110,
    )
    shrink(path)
    return ", ".join(f"{r} reached, {m} certified minima marked" for r, m in marks)


IMAGES = ("fig1.png", "fig2.png", "rantzer_nav.png", "formation.png", "formation_v1.png", "audit_gap_trap.png")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=(__doc__ or "").splitlines()[0])
    parser.add_argument("--out", type=Path, default=ROOT / "docs" / "img", help="output directory")
    parser.add_argument("--only", choices=("formation_gap.png",), default=None, help="regenerate this image only")
    args = parser.parse_args(argv)
    os.environ.setdefault("MPLBACKEND", "Agg")
    os.environ.setdefault("SDL_VIDEODRIVER", "dummy")
    t0 = time.perf_counter()
    args.out.mkdir(parents=True, exist_ok=True)
    names: tuple[str, ...] = ("formation_gap.png",)
    if args.only is None:
        reproduce(args.out)
        print("rantzer_nav.png:", nav_frame(args.out / "rantzer_nav.png"))
        print("formation.png:", formation_frame(args.out / "formation.png"))
        print("formation_v1.png:", formation_v1_frame(args.out / "formation_v1.png"))
        audit_plot(args.out / "audit_gap_trap.png")
        names = (*IMAGES, "formation_gap.png")
    print("formation_gap.png:", formation_gap(args.out / "formation_gap.png"))
    for name in names:
        size = (args.out / name).stat().st_size
        print(f"{name}: {size / 1000:.0f} kB")
        if size > MAX_BYTES:
            print(f"{name}: {size} bytes > {MAX_BYTES}", file=sys.stderr)
            return 1
    print(f"wrote {args.out} in {time.perf_counter() - t0:.1f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
