"""Formation potential phi = a + r_F and controller (8) (docs/theory.md, "Formations" and "Derivatives and
traces"), by their defining properties."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pytest
from hypothesis import assume, given
from hypothesis import strategies as st

from rantzer_envs.core import formation as fm
from rantzer_envs.core.profile import RepulsiveProfile


@dataclass
class Config:
    q: np.ndarray  # (N, 2)
    edges: np.ndarray  # (E, 2)
    offsets: np.ndarray  # (E, 2)
    k_f: float
    profile: RepulsiveProfile
    r_a: float
    sensing: float

    @property
    def n(self) -> int:
        return self.q.shape[0]

    def table(self) -> fm.NeighbourTable:
        return fm.neighbour_table(self.n, self.edges, self.offsets)


def make_config(seed: int, n: int) -> Config:
    """A random connected graph, offsets, and positions with several pairs inside the repulsion zone."""
    rng = np.random.default_rng(seed)
    r_a = float(rng.uniform(0.02, 0.1))
    d = float(rng.uniform(0.05, 0.3))
    profile = RepulsiveProfile(k_r=float(rng.uniform(1e-4, 1e-2)), c=float(rng.uniform(1 / 6, 0.7)) * d, d=d)
    zone = float(np.sqrt(d + 4 * r_a**2))
    sensing = zone * float(rng.uniform(1.0, 1.5))
    order = rng.permutation(n)
    edges = [(int(order[k]), int(order[rng.integers(k)])) for k in range(1, n)]  # spanning tree
    for i in range(n):
        for j in range(i + 1, n):
            if rng.uniform() < 0.3 and (i, j) not in edges and (j, i) not in edges:
                edges.append((i, j))
    offsets = rng.normal(size=(len(edges), 2)) * zone
    q = rng.uniform(-1, 1, size=(n, 2)) * zone * np.sqrt(n)
    return Config(q, np.array(edges), offsets, float(rng.uniform(0.1, 3.0)), profile, r_a, sensing)


def numeric_jacobian(f, x: np.ndarray, h: float) -> np.ndarray:  # type: ignore[no-untyped-def]
    """Central differences of ``f: (N, 2) -> array`` w.r.t. the 2N coordinates; shape ``(*out, 2N)``."""
    cols = []
    for i in range(x.size):
        e = np.zeros_like(x)
        e.flat[i] = h
        cols.append((np.asarray(f(x + e)) - np.asarray(f(x - e))) / (2 * h))
    return np.stack(cols, axis=-1)


def _min_pair_beta(cfg: Config) -> float:
    beta = fm.pair_betas(cfg.q, cfg.r_a) + np.eye(cfg.n) * 1e9
    return float(beta.min())


configs = st.tuples(st.integers(0, 2**31 - 1), st.integers(3, 6))


def _draw(args: tuple[int, int]) -> Config:
    cfg = make_config(*args)
    assume(_min_pair_beta(cfg) > 0.05 * cfg.profile.d)
    return cfg


def _phi(cfg: Config, q: np.ndarray) -> np.ndarray:
    return fm.phi(q, cfg.edges, cfg.offsets, cfg.k_f, cfg.profile, cfg.r_a, cfg.sensing)


def _grad(cfg: Config, q: np.ndarray) -> np.ndarray:
    return fm.grad_phi(q, cfg.edges, cfg.offsets, cfg.k_f, cfg.profile, cfg.r_a, cfg.sensing)


@given(configs)
def test_grad_matches_central_differences(args: tuple[int, int]) -> None:
    cfg = _draw(args)
    g = _grad(cfg, cfg.q)
    assert g.shape == (cfg.n, 2)
    h = 1e-7 * np.sqrt(cfg.profile.d)
    num = numeric_jacobian(lambda p: _phi(cfg, p), cfg.q, h).reshape(cfg.n, 2)
    np.testing.assert_allclose(g, num, rtol=1e-5, atol=1e-6 * (1 + np.abs(g).max()))


def test_generated_configs_exercise_repulsion() -> None:
    """The strategy is meaningful: most drawn configurations have a pair inside the zone (beta < d)."""
    active = 0
    for seed in range(40):
        cfg = make_config(seed, 5)
        beta = fm.pair_betas(cfg.q, cfg.r_a) + np.eye(cfg.n) * 1e9
        active += bool(np.any((beta < cfg.profile.d) & (beta > 0)))
    assert active >= 20


@given(configs)
def test_trace_hessian_matches_numeric_hessian(args: tuple[int, int]) -> None:
    cfg = _draw(args)
    h = 1e-6 * np.sqrt(cfg.profile.d)
    hess = numeric_jacobian(lambda p: _grad(cfg, p).reshape(-1), cfg.q, h)
    degrees = cfg.table().degrees
    trace = fm.trace_hess_phi(cfg.q, degrees, cfg.k_f, cfg.profile, cfg.r_a, cfg.sensing)
    scale = 1 + np.abs(hess).max()
    assert float(trace) == pytest.approx(float(np.trace(hess)), rel=1e-5, abs=1e-5 * scale)
    np.testing.assert_allclose(hess, hess.T, atol=1e-5 * scale)


def test_trace_of_attraction_is_4_kf_sum_degrees() -> None:
    """docs/theory.md, "Derivatives and traces": 4 k_f sum |N_i| (the paper prints 2 k_f), here with all robots out
    of range."""
    cfg = make_config(1, 5)
    q = np.arange(10.0).reshape(5, 2) * 10.0
    degrees = cfg.table().degrees
    trace = fm.trace_hess_phi(q, degrees, cfg.k_f, cfg.profile, cfg.r_a, cfg.sensing)
    assert float(trace) == pytest.approx(4 * cfg.k_f * degrees.sum(), rel=1e-12)
    assert degrees.sum() == 2 * len(cfg.edges)


@given(configs)
def test_controller_8_is_minus_half_gradient(args: tuple[int, int]) -> None:
    cfg = _draw(args)
    u = fm.controller_8(cfg.q, cfg.table(), cfg.k_f, cfg.profile, cfg.r_a, cfg.sensing)
    g = _grad(cfg, cfg.q)
    np.testing.assert_allclose(u, -0.5 * g, rtol=1e-12, atol=1e-12 * (1 + np.abs(g).max()))


def test_controller_8_batched_equals_single() -> None:
    cfgs = [make_config(7, 4)]
    cfg = cfgs[0]
    rng = np.random.default_rng(2)
    qs = cfg.q + rng.normal(size=(6, 4, 2)) * 0.01
    table = cfg.table()
    batched = fm.controller_8(qs, table, cfg.k_f, cfg.profile, cfg.r_a, cfg.sensing)
    assert batched.shape == (6, 4, 2)
    for b in range(6):
        single = fm.controller_8(qs[b], table, cfg.k_f, cfg.profile, cfg.r_a, cfg.sensing)
        np.testing.assert_allclose(batched[b], single, rtol=1e-13, atol=1e-15)


@given(configs)
def test_local_controller_from_local_data_equals_controller_8(args: tuple[int, int]) -> None:
    """Each robot's control from its own N_i (edge list) and M_i (range test) only, with junk in padding."""
    cfg = _draw(args)
    u8 = fm.controller_8(cfg.q, cfg.table(), cfg.k_f, cfg.profile, cfg.r_a, cfg.sensing)
    for i in range(cfg.n):
        errors, rel = [], []
        for (a, b), c in zip(cfg.edges, cfg.offsets):
            if a == i:
                errors.append(cfg.q[i] - cfg.q[b] - c)
            elif b == i:
                errors.append(cfg.q[i] - cfg.q[a] + c)  # c_ji = -c_ij
        for j in range(cfg.n):
            if j != i and np.linalg.norm(cfg.q[j] - cfg.q[i]) <= cfg.sensing:
                rel.append(cfg.q[j] - cfg.q[i])
        junk = np.array([[np.nan, 1e6]])  # padding slots: any value where not valid
        err = np.concatenate([np.array(errors).reshape(-1, 2), junk])
        rl = np.concatenate([np.array(rel).reshape(-1, 2), junk])
        nvalid = np.r_[np.ones(len(errors), bool), False]
        svalid = np.r_[np.ones(len(rel), bool), False]
        u = fm.local_controller(err, nvalid, rl, svalid, cfg.k_f, cfg.profile, cfg.r_a)
        np.testing.assert_allclose(u, u8[i], rtol=1e-12, atol=1e-12 * (1 + np.abs(u8).max()))


def _laplacian(n: int, edges: np.ndarray) -> np.ndarray:
    lap = np.zeros((n, n))
    for i, j in edges:
        lap[i, i] += 1
        lap[j, j] += 1
        lap[i, j] -= 1
        lap[j, i] -= 1
    return lap


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_attractive_hessian_is_graph_laplacian_and_singular(seed: int) -> None:
    cfg = make_config(seed, 5)
    hess = numeric_jacobian(
        lambda p: numeric_jacobian(lambda r: fm.attractive_potential(r, cfg.edges, cfg.offsets, cfg.k_f), p, 1e-4),
        cfg.q,
        1e-4,
    )
    expected = 2 * cfg.k_f * np.kron(_laplacian(cfg.n, cfg.edges), np.eye(2))
    np.testing.assert_allclose(hess, expected, atol=1e-5 * cfg.k_f)
    # singular exactly along the two translations; rank 2N - 2 for a connected graph
    for t in (np.tile([1.0, 0.0], cfg.n), np.tile([0.0, 1.0], cfg.n)):
        np.testing.assert_allclose(expected @ t, 0.0, atol=1e-12)
    assert np.linalg.matrix_rank(expected) == 2 * cfg.n - 2
    # and a (hence phi with repulsion off) is invariant under translation
    shift = np.array([0.37, -1.2])
    a0 = fm.attractive_potential(cfg.q, cfg.edges, cfg.offsets, cfg.k_f)
    a1 = fm.attractive_potential(cfg.q + shift, cfg.edges, cfg.offsets, cfg.k_f)
    assert float(a1) == pytest.approx(float(a0), rel=1e-12)


def test_gamma_sums_to_a_and_table_degrees() -> None:
    cfg = make_config(4, 6)
    table = cfg.table()
    g = fm.gamma(cfg.q, table, cfg.k_f)
    assert g.shape == (6,)
    a = fm.attractive_potential(cfg.q, cfg.edges, cfg.offsets, cfg.k_f)
    assert float(np.sum(g)) == pytest.approx(float(a), rel=1e-12)
    expected_deg = np.bincount(cfg.edges.reshape(-1), minlength=6)
    np.testing.assert_array_equal(table.degrees, expected_deg)


def test_repulsion_inf_on_overlap_and_inputs_unchanged() -> None:
    cfg = make_config(5, 3)
    q = np.array([[0.0, 0.0], [cfg.r_a, 0.0], [5.0, 5.0]])  # robots 0 and 1 overlap
    q_copy = q.copy()
    assert _phi(cfg, q) == np.inf
    np.testing.assert_array_equal(q, q_copy)
