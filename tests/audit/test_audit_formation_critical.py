"""Formation critical points: Hess phi against finite differences, Newton against scipy, the swap's saddles, the
certified minimum of trap-square, the safe k_f and bad input."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.optimize import root

from rantzer_envs.audit.formation import audit_formation
from rantzer_envs.audit.formation_critical import classify, newton_formation, translation_complement
from rantzer_envs.audit.formation_search import minimum_basin, structured_starts
from rantzer_envs.core import formation as fcore
from rantzer_envs.core.bounds import gain_bound_formation
from rantzer_envs.scenes.formations import formation_preset


def _args(spec, k_f):
    return (spec.edge_array, spec.offset_array, k_f, spec.repulsion, spec.robot_radius, spec.sensing_range)


def _bound(spec):
    return gain_bound_formation(spec.repulsion, spec.robot_radius, spec.degrees)


@pytest.mark.parametrize("name", ["triangle", "trap-square", "trap-random7"])
def test_hessian_matches_finite_differences_and_the_trace(name):
    spec = formation_preset(name)
    rng = np.random.default_rng(1)
    d = np.linalg.norm(spec.desired[:, None] - spec.desired[None], axis=-1) + 9 * np.eye(spec.num_robots)
    q = spec.desired * (0.3 / d.min()) + rng.normal(0.0, 0.01, spec.desired.shape)  # squeezed: repulsion active
    k_f = 1.3
    hess = fcore.hess_phi(q, *_args(spec, k_f))
    h = 1e-6
    numeric = np.zeros_like(hess)
    for k in range(q.size):
        dq = np.zeros(q.size)
        dq[k] = h
        dq = dq.reshape(q.shape)
        numeric[:, k] = (
            (fcore.grad_phi(q + dq, *_args(spec, k_f)) - fcore.grad_phi(q - dq, *_args(spec, k_f))) / (2 * h)
        ).ravel()
    beta = fcore.pair_betas(q, spec.robot_radius)[~np.eye(len(q), dtype=bool)]
    assert np.any(beta < spec.repulsion.d) and np.all(beta > 0)  # repulsion active, no overlap
    np.testing.assert_allclose(hess, numeric, atol=1e-6 * np.max(np.abs(hess)))
    np.testing.assert_allclose(hess, hess.T, atol=1e-12)
    trace = fcore.trace_hess_phi(q, spec.degrees, k_f, spec.repulsion, spec.robot_radius, spec.sensing_range)
    assert np.trace(hess) == pytest.approx(float(trace), rel=1e-12)
    # batched like the gradient
    both = fcore.hess_phi(np.stack([q, spec.desired]), *_args(spec, k_f))
    np.testing.assert_allclose(both[0], hess, rtol=1e-14)


def test_translation_complement_is_orthonormal_and_orthogonal_to_translations():
    basis = translation_complement(5)
    assert basis.shape == (10, 8)
    np.testing.assert_allclose(basis.T @ basis, np.eye(8), atol=1e-12)
    shift = np.tile([1.0, 0.0], 5)
    np.testing.assert_allclose(basis.T @ shift, 0.0, atol=1e-12)


def test_swap_of_two_robots_on_a_line_gives_saddles_only():
    spec = formation_preset("line", 2)
    report = audit_formation(spec, safe_gain=False)
    points = report.critical_points
    assert points is not None and len(points) >= 2
    kinds = {p.kind for p in points if not p.at_formation}
    assert kinds == {"saddle"}
    assert report.spurious_minima == 0
    (saddle,) = [p for p in points if not p.at_formation]
    # the swapped pair pressed together on the line: one negative (rotation) and one positive eigenvalue
    assert saddle.eigenvalues.shape == (2,) and saddle.eigenvalues[0] < 0 < saddle.eigenvalues[1]
    assert abs(saddle.q[0, 1] - saddle.q[1, 1]) < 1e-9 and saddle.q[0, 0] > saddle.q[1, 0]
    assert any(p.at_formation and p.kind == "minimum" for p in points)


@pytest.mark.parametrize("name", ["trap-square", "trap-random7"])
def test_critical_points_agree_with_scipy_root(name):
    spec = formation_preset(name)
    k_f = 1.1 * _bound(spec)
    report = audit_formation(spec, safe_gain=False)
    assert report.critical_points
    for p in report.critical_points[:4]:
        sol = root(
            lambda x: fcore.grad_phi(x.reshape(-1, 2), *_args(spec, k_f)).ravel(), (p.q + 1e-5).ravel(), tol=1e-13
        )
        x = sol.x.reshape(-1, 2)
        x -= x.mean(axis=0)
        assert np.linalg.norm(fcore.grad_phi(x, *_args(spec, k_f))) < 1e-8
        assert np.max(np.abs(x - p.q)) < 1e-9


def test_trap_square_has_a_certified_spurious_minimum_with_a_basin_and_a_safe_gain():
    spec = formation_preset("trap-square")
    bound = _bound(spec)
    report = audit_formation(spec)
    minima = [p for p in report.critical_points if p.spurious_minimum]
    assert len(minima) == 2  # the two mirror images: either opposite pair swapped
    m = minima[0]
    assert m.eigenvalues.shape == (6,) and m.eigenvalues[0] > 0
    assert m.formation_error > 0.3 and m.grad_norm < 1e-8
    dist = np.linalg.norm(m.q[:, None] - m.q[None], axis=-1) + 9 * np.eye(4)
    # repulsion active at the minimum (inside the zone), inactive at the formation (the spec checks it)
    assert 2 * spec.robot_radius < dist.min() < 0.4
    basin = minimum_basin(spec, report.gain, m, samples=24)
    assert basin.trapped == basin.samples == 24
    assert 1.1 * bound < report.safe.gain < 1.5 * bound
    lo, hi = report.safe.bracket
    assert hi - lo <= 0.011 * hi
    # above the safe gain the minimum is gone, below it is certified again
    assert audit_formation(spec, gain=1.01 * report.safe.gain, safe_gain=False).spurious_minima == 0
    assert audit_formation(spec, gain=0.99 * lo, safe_gain=False).spurious_minima >= 1
    data = report.to_dict()
    for key in ("critical_points", "spurious_minima", "safe_gain", "safe_gain_bracket", "paper_gain", "seeds"):
        assert key in data


def test_classify_reads_the_reduced_hessian():
    spec = formation_preset("square")
    p = classify(spec, 1.0, spec.desired.copy(), 0.0)
    assert p.kind == "minimum" and p.at_formation and not p.spurious_minimum
    assert np.all(p.eigenvalues > 0) and p.eigenvalues.shape == (6,)


def test_structured_starts_are_collision_free_and_labelled():
    spec = formation_preset("hexagon")
    starts, labels = structured_starts(spec, seed=0)
    assert len(starts) == len(labels) > 10
    assert {lbl.split(" ")[0] for lbl in labels} >= {"swap", "rotated", "permutation", "between", "wrong-side"}
    d = np.linalg.norm(starts[:, :, None] - starts[:, None], axis=-1) + 9 * np.eye(6)
    assert np.all(d > 2 * spec.robot_radius)
    few, _ = structured_starts(spec, seed=0, limit=7)
    assert len(few) == 7


def test_newton_converges_from_a_flow_end_to_the_float_floor():
    spec = formation_preset("trap-square")
    k_f = 1.1 * _bound(spec)
    report = audit_formation(spec, safe_gain=False)
    m = next(p for p in report.critical_points if p.spurious_minimum)
    res = newton_formation(spec, k_f, (m.q + 0.01)[None])
    assert res.converged[0] and res.grad_norm[0] < 1e-10
    np.testing.assert_allclose(res.q[0] - res.q[0].mean(axis=0), m.q, atol=1e-9)


def _formation_file(tmp_path, name, edges, offsets):
    path = tmp_path / f"{name}.yaml"
    lines = ["num_robots: 3", "robot_radius: 0.1", "sensing_range: 0.4", f"edges: {edges}", f"offsets: {offsets}"]
    lines += ["repulsion: {k_r: 0.0002, c: 0.04, d: 0.12}"]
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")
    return path


def test_bad_formation_input_is_one_line_and_exit_2(tmp_path, capsys):
    from rantzer_envs.cli import main

    cases = {
        "disconnected": ("[[0, 1]]", "[[1.0, 0.0]]", "disconnected"),
        "infeasible": ("[[0, 1], [1, 2], [2, 0]]", "[[1.0, 0.0], [1.0, 0.0], [1.0, 0.0]]", "inconsistent"),
    }
    for name, (edges, offsets, word) in cases.items():
        path = _formation_file(tmp_path, name, edges, offsets)
        assert main(["audit", str(path)]) == 2
        err = capsys.readouterr().err.strip()
        assert len(err.splitlines()) == 1 and word in err, err
