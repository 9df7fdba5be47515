"""Formations among obstacles (the goal and shape tasks of formation_v1): Hess phi_G against finite differences,
critical points against scipy's root solve, a certified minimum at a narrow gap and its safe gain, the episode
generators of formation-trap / formation-passage, and the CLI's bad input."""

from __future__ import annotations

import json

import numpy as np
import pytest
from scipy.optimize import root

from rantzer_envs.audit.flows import formation_flow
from rantzer_envs.audit.formation_episodes import (
    SAFE_MARGIN,
    formation_passage_episodes,
    gap_trap_episodes,
    row_gap_world,
    shape_trap_episodes,
    verify_world_start,
)
from rantzer_envs.audit.formation_goal import audit_world, world_bounds, world_flow
from rantzer_envs.audit.formation_search import flow_dt
from rantzer_envs.audit.formation_world import FormationWorld, newton_world, solve_world_points
from rantzer_envs.core import formation as fcore
from rantzer_envs.core.flow import FlowOutcome
from rantzer_envs.scenes import formations as fp


def _gap(clearance: float = 0.1) -> tuple[FormationWorld, np.ndarray]:
    return row_gap_world(fp.line(4), clearance, goal_ratio=0.1, obstacle_radius=0.2)


def test_hess_phi_goal_matches_finite_differences_and_its_trace():
    world, start = _gap()
    spec = world.spec
    k_f = 1.3
    rng = np.random.default_rng(0)
    q = start - np.array([start[2, 0], 0.0]) + rng.normal(0, 0.02, size=start.shape)  # robot 2 in the gap
    assert world.active_obstacles(q)
    hess = world.hessian(k_f, q)
    eps = 1e-6
    num = np.zeros_like(hess)
    flat = q.ravel()
    for k in range(flat.size):
        e = np.zeros_like(flat)
        e[k] = eps
        gp = world.gradient(k_f, (flat + e).reshape(q.shape)).ravel()
        gm = world.gradient(k_f, (flat - e).reshape(q.shape)).ravel()
        num[:, k] = (gp - gm) / (2 * eps)
    assert np.max(np.abs(num - hess)) < 1e-5 * max(1.0, float(np.max(np.abs(hess))))
    np.testing.assert_allclose(hess, hess.T, atol=1e-12)
    trace = fcore.trace_hess_phi_goal(
        q, spec.degrees, k_f, spec.repulsion, spec.robot_radius, spec.sensing_range,
        world.goal_gain(k_f), world.centers, world.inflated,
    )  # fmt: skip
    assert np.trace(hess) == pytest.approx(float(trace), rel=1e-12)
    batched = world.hessian(k_f, np.stack([q, q + 0.01]))
    np.testing.assert_allclose(batched[0], hess, rtol=0, atol=1e-12)


def test_critical_points_agree_with_scipy_root():
    world, _ = _gap()
    k_f = 1.1 * world_bounds(world)[0]
    report = audit_world(world, safe_gain=False)
    assert report.spurious_minima >= 1
    assert any(p.at_target for p in report.critical_points)
    for p in report.critical_points[:6]:
        sol = root(lambda x: world.gradient(k_f, x.reshape(-1, 2)).ravel(), (p.q + 1e-5).ravel(), tol=1e-14)
        x = sol.x.reshape(-1, 2)
        assert np.linalg.norm(world.gradient(k_f, x)) < 1e-8
        assert np.max(np.abs(x - p.q)) < 1e-9


def test_a_narrow_gap_holds_a_certified_minimum_that_a_safe_gain_removes():
    world, start = _gap(0.1)
    bound = world_bounds(world)[0]
    paper = 1.1 * bound
    result = world_flow(world, paper, start[None])
    assert result.outcome[0] == FlowOutcome.STALLED
    points = solve_world_points(world, paper, result.final)
    minima = [p for p in points if p.spurious_minimum]
    assert minima
    m = minima[0]
    assert m.eigenvalues.size == 2 * world.num_robots and m.eigenvalues[0] > 0
    assert not m.at_target and m.in_arena
    # the leading robot sits between the two discs that flank the gap
    gap_discs = {int(k) for k in np.flatnonzero(np.abs(world.centers[:, 1]) < 1.0)}
    assert set(m.obstacles) <= gap_discs and len(m.obstacles) == 2
    res = newton_world(world, paper, (m.q + 1e-3)[None])
    assert res.converged[0]
    np.testing.assert_allclose(res.q[0], m.q, atol=1e-9)
    found, safe = verify_world_start(world, start, paper)
    assert found is not None and safe is not None and safe > paper
    assert world_flow(world, SAFE_MARGIN * safe, start[None]).outcome[0] == FlowOutcome.CONVERGED
    # the same team, its safe passage open: the paper gain passes
    wide, wide_start = _gap(1.5)
    assert world_flow(wide, paper, wide_start[None]).outcome[0] == FlowOutcome.CONVERGED


def test_shape_task_among_obstacles_reads_free_points_modulo_translation():
    spec = fp.formation_preset("square")
    world = FormationWorld(spec=spec, centers=[[5.0, 5.0]], radii=[0.3], arena=((-2, -2), (7, 7)))
    assert world.task == "shape"
    points = solve_world_points(world, 1.0, (spec.desired + 0.05)[None])
    assert points and points[0].at_target and points[0].eigenvalues.size == 2 * spec.num_robots - 2


def test_world_input_errors_name_the_field():
    spec = fp.line(4)
    with pytest.raises(ValueError, match=r"goal slot .* inside obstacle 0"):
        FormationWorld(spec=spec, centers=[[0.0, 0.0]], radii=[0.3], goal=(1.5, 0.0))
    with pytest.raises(ValueError, match="outside arena"):
        FormationWorld(spec=spec, centers=[[0.0, 0.0]], radii=[0.3], arena=((-2, -2), (2, 2)), goal=(1.5, 1.0))
    with pytest.raises(ValueError, match="radii"):
        FormationWorld(spec=spec, centers=[[0.0, 0.0]], radii=[-1.0], goal=(5.0, 0.0))
    with pytest.raises(ValueError, match="goal_ratio"):
        FormationWorld(spec=spec, centers=[[0.0, 0.0]], radii=[0.3], goal=(5.0, 0.0), goal_ratio=0.0)


def _flow_converges(spec, k_f, q):
    dt = flow_dt(spec, k_f)
    span = float(np.max(np.ptp(q, axis=0))) + 0.4
    res = formation_flow(spec, k_f, q[None], dt=dt, max_speed=0.1 * span * 0.05 / dt, max_steps=12_000)
    return res.outcome[0] == FlowOutcome.CONVERGED


@pytest.mark.slow
def test_shape_trap_episodes_are_trapped_at_the_paper_gain_and_free_at_the_safe_gain():
    episodes = shape_trap_episodes("trap-square", 2, seed=0)
    assert len(episodes) == 2
    for ep in episodes:
        q = np.asarray(ep.start)
        assert ep.trapped and ep.task == "shape" and ep.safe_gain > ep.paper_gain
        assert not _flow_converges(ep.spec, ep.paper_gain, q)
        assert _flow_converges(ep.spec, SAFE_MARGIN * ep.safe_gain, q)
        json.dumps(ep.to_dict())


@pytest.mark.slow
def test_gap_trap_and_passage_episodes_play_in_formation_v1():
    from rantzer_envs import formation_v1

    traps = gap_trap_episodes(1, seed=0)
    passages = formation_passage_episodes(2, seed=0)
    assert len(traps) == 1 and len(passages) == 2
    trap = traps[0]
    world = trap.world()
    q0 = np.asarray(trap.start)[None]
    assert world_flow(world, trap.paper_gain, q0).outcome[0] != FlowOutcome.CONVERGED
    assert world_flow(world, SAFE_MARGIN * trap.safe_gain, q0).outcome[0] == FlowOutcome.CONVERGED
    for ep in [trap, *passages]:
        env = formation_v1.parallel_env(**ep.env_kwargs())
        env.reset(seed=0, options=ep.reset_options())
        np.testing.assert_allclose(env.unwrapped.engine.positions[0], np.asarray(ep.start), atol=1e-12)
        assert json.loads(json.dumps(ep.to_dict()))["suite"] == ep.suite


def _scene_file(tmp_path, world):
    from rantzer_envs.scenes.io import nav_scene_to_dict
    from rantzer_envs.scenes.model import NavScene, Obstacle

    scene = NavScene(
        goal=world.goal,
        repulsion=world.spec.repulsion,
        obstacles=tuple(Obstacle(center=tuple(c), radius=float(r)) for c, r in zip(world.centers, world.radii)),
        robot_radius=world.spec.robot_radius,
        arena=world.arena,
        name="gap",
    )
    path = tmp_path / "gap.json"
    path.write_text(json.dumps(nav_scene_to_dict(scene)), encoding="utf-8")
    return path


@pytest.mark.slow
def test_cli_audits_a_formation_world_as_json(tmp_path, capsys):
    from rantzer_envs.cli import main

    world, _ = row_gap_world(fp.line(5), 0.1, goal_ratio=0.1, obstacle_radius=0.2)
    path = _scene_file(tmp_path, world)
    assert main(["audit", "line", "--scene", str(path), "--goal-ratio", "0.1", "--basins", "8", "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    for key in ("task", "critical_points", "spurious_minima", "safe_gain", "paper_bound", "paper_gain", "goal_bound"):
        assert key in data
    assert data["kind"] == "formation-world" and data["task"] == "goal" and data["samples"] == 8
    assert 0 <= data["trapped_ci"][0] <= data["trapped_fraction"] <= data["trapped_ci"][1] <= 1


@pytest.mark.parametrize(
    ("extra", "needle"),
    [
        (["--goal", "0,0"], "goal slot"),
        (["--task", "shape", "--goal", "3,0"], "only --task goal"),
        (["--goal", "1,2,3"], "--goal"),
        (["--goal-ratio", "-1"], "--goal-ratio"),
    ],
)
def test_cli_bad_world_input_is_one_line_and_exit_2(tmp_path, capsys, extra, needle):
    from rantzer_envs.cli import main

    world, _ = row_gap_world(fp.line(5), 0.1, goal_ratio=0.1, obstacle_radius=0.2)
    path = _scene_file(tmp_path, world)
    try:
        code = main(["audit", "line", "--scene", str(path), *extra])
    except SystemExit as exc:  # argparse's own errors
        code = exc.code
    assert code == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and needle in err, err


def test_cli_disconnected_formation_with_a_scene_is_one_line_and_exit_2(tmp_path, capsys):
    from rantzer_envs.cli import main

    world, _ = row_gap_world(fp.line(5), 0.1, goal_ratio=0.1, obstacle_radius=0.2)
    scene = _scene_file(tmp_path, world)
    spec = tmp_path / "bad.yaml"
    spec.write_text(
        "num_robots: 3\nrobot_radius: 0.1\nsensing_range: 0.4\nedges: [[0, 1]]\noffsets: [[1.0, 0.0]]\n"
        "repulsion: {k_r: 0.0002, c: 0.04, d: 0.12}\n",
        encoding="utf-8",
    )
    assert main(["audit", str(spec), "--scene", str(scene)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "disconnected" in err, err
