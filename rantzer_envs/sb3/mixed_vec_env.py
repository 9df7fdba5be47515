"""Several batched formation_v1 engines (each its own ``N``, task, world) behind one SB3 ``VecEnv``.

A batched engine plays one team size; a policy shared across team sizes trains on several at once.
:class:`MixedFormationVecEnv` puts :class:`~rantzer_envs.sb3.BatchedFormationVecEnv` groups side by side: the
slots of group 0 first (copy-major, as in each group), then those of group 1, and so on. Every group must give
observations of one size (fix ``max_degree``, ``max_sensed``, ``max_obstacles`` and, to mix the shape and goal
tasks, ``goal_flag=True``); the observation space is the union of the groups' boxes. Group ``g``'s copy ``b`` is
seeded ``seed + offset_g + b`` (``offset_g`` the copies of the groups before it), so no two copies share a seed.

``time_penalty`` (training only) is subtracted from every slot's reward at every step. The env's formation and goal
terms are potential differences, whose sum over an episode does not depend on how fast the team moves (and the
success bonus, hundreds of steps ahead, is discounted away): without a cost of time a learner is as well off
creeping as moving, and creeping touches nothing.

``precision_shaping`` ``w`` (training only) adds ``w (Phi(o') - Phi(o))`` to each slot's reward, with
``Phi(o) = -log(PRECISION_EPS + r(o))`` and ``r(o)`` the robot's largest error in its own observation ``o`` (its
edge errors ``|q_i - q_j - c_ij|`` and, in the goal task, its goal-slot error, in ``L``); at an episode's end ``o'``
is the terminal observation. The env's formation term is the decrease of a quadratic, which fades near the shape:
from an error of ``0.04 L`` to the evaluation's tolerance of ``0.02 L`` it pays ``6e-4``, less than one step of the
time penalty. The log potential pays ``w log(5/3)`` (0.51 w) for the same progress. A potential difference, it adds
up over an episode to ``w (Phi(end) - Phi(start))`` however the robot moves.

``clearance_shaping`` ``w_c`` (training only) adds ``w_c (Psi(o') - Psi(o))``, a barrier potential of the robot's
sensed rows: ``Psi(o) = sum_rows min(0, log(max(c, CLEARANCE_EPS) / c_max))`` with ``c`` the row's clearance (a
sensed robot: centre distance minus ``2 r_a``; an obstacle: distance to its inflated radius; a wall: distance
minus ``r_a``; in ``L``) and ``c_max`` its clearance at the edge of the sensing range (so that a row enters and
leaves at 0). The env's collision penalty comes at the contact only; the barrier charges each step of approach
and pays back each step of retreat, so that passing a robot costs nothing in the end but closing in on it costs
at once.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from stable_baselines3.common.vec_env.base_vec_env import VecEnvIndices, VecEnvObs, VecEnvStepReturn

from rantzer_envs.sb3.batched_vec_env import BatchedFormationVecEnv
from rantzer_envs.sb3.slot_vec_env import SlotVecEnv
from rantzer_envs.validation import is_int

#: ``env_kwargs`` of a mixed run that are this VecEnv's own (training rewards), not formation_v1 arguments.
VEC_ENV_KEYS = ("time_penalty", "precision_shaping", "clearance_shaping")
#: ``eps`` of the precision potential ``-log(eps + r)`` (in ``L``): half the evaluation's success tolerance.
PRECISION_EPS = 0.01
#: Smallest clearance (in ``L``) of the barrier ``log(c / c_max)``: a contact counts as this clearance.
CLEARANCE_EPS = 0.005


def parse_mix(mix: object, common: Mapping[str, Any]) -> list[tuple[int, dict[str, Any]]]:
    """``[(n_copies, env_kwargs), ...]`` of a mix: a list of mappings, each ``n_copies`` (>= 1) and the
    ``formation_v1`` arguments of that group (over ``common``); ``ValueError`` naming the bad entry."""
    if not isinstance(mix, (list, tuple)) or not mix:
        raise ValueError(f"mix={mix!r}: must be a non-empty list of groups {{n_copies: int, ...env kwargs}}")
    out = []
    for k, group in enumerate(mix):
        if not isinstance(group, Mapping) or "n_copies" not in group:
            raise ValueError(f"mix[{k}]={group!r}: must be a mapping with n_copies and formation_v1 arguments")
        n = group["n_copies"]
        if not is_int(n) or n < 1:
            raise ValueError(f"mix[{k}].n_copies={n!r}: must be an integer >= 1")
        kwargs = {**dict(common), **{key: v for key, v in group.items() if key != "n_copies"}}
        out.append((int(n), kwargs))
    return out


class MixedFormationVecEnv(SlotVecEnv):
    """Parameter-sharing VecEnv over several batched formation_v1 engines (module docstring).

    Parameters
    ----------
    groups : sequence of (n_copies, env_kwargs)
        Each a :class:`BatchedFormationVecEnv` of ``n_copies`` copies of ``formation_v1.parallel_env(**env_kwargs)``.
    seed : int or None
        Base seed of the first reset.
    kernels : {"auto", "numpy", "numba"}
    time_penalty : float
        Subtracted from every reward (``>= 0``; module docstring).
    precision_shaping : float
        Weight of the log-error potential difference added to every reward (``>= 0``; module docstring).
    clearance_shaping : float
        Weight of the clearance barrier's potential difference added to every reward (``>= 0``; module docstring).
    """

    def __init__(
        self,
        groups: Sequence[tuple[int, Mapping[str, Any]]],
        seed: int | None = None,
        kernels: str = "auto",
        time_penalty: float = 0.0,
        precision_shaping: float = 0.0,
        clearance_shaping: float = 0.0,
    ) -> None:
        weights = (
            ("time_penalty", time_penalty),
            ("precision_shaping", precision_shaping),
            ("clearance_shaping", clearance_shaping),
        )
        for name, value in weights:
            if isinstance(value, bool) or not isinstance(value, (int, float)) or not value >= 0:
                raise ValueError(f"{name}={value!r}: must be a number >= 0")
        self.time_penalty = float(time_penalty)
        self.precision_shaping = float(precision_shaping)
        self.clearance_shaping = float(clearance_shaping)
        if not groups:
            raise ValueError("groups: must hold at least one (n_copies, env_kwargs) group")
        self.groups = [BatchedFormationVecEnv(n_copies=n, kernels=kernels, **dict(kw)) for n, kw in groups]
        self.group_kwargs = [dict(kw) for _, kw in groups]
        sizes = {g.observation_space.shape for g in self.groups}
        if len(sizes) != 1:
            detail = ", ".join(f"group {k}: {g.observation_space.shape}" for k, g in enumerate(self.groups))
            raise ValueError(
                f"groups: observation sizes differ ({detail}); fix max_degree, max_sensed, max_obstacles and set "
                "goal_flag=True to mix the shape and goal tasks"
            )
        boxes = [g.observation_space for g in self.groups]
        low = np.min([b.low for b in boxes], axis=0)  # type: ignore[attr-defined]
        high = np.max([b.high for b in boxes], axis=0)  # type: ignore[attr-defined]
        space = spaces.Box(low.astype(np.float32), high.astype(np.float32), dtype=np.float32)
        counts = [g.num_envs for g in self.groups]
        self._bounds = np.concatenate([[0], np.cumsum(counts)]).astype(int)
        self._copy_offsets = np.concatenate([[0], np.cumsum([g.n_copies for g in self.groups])]).astype(int)
        super().__init__(int(self._bounds[-1]), space, self.groups[0].action_space)
        self.render_mode = None
        self._actions: np.ndarray | None = None
        self._layout = self.groups[0].engine.layout
        self._potential: np.ndarray | None = None
        # (2 r_a, r_a, R_s) of every slot's group, in its observations' unit L: columns (num_envs, 1) each
        scales = np.concatenate([np.repeat([self._scales(g)], g.num_envs, axis=0) for g in self.groups])
        self._pair, self._radius, self._reach = (scales[:, k : k + 1] for k in range(3))
        if seed is not None:
            self.seed(seed)

    @property
    def n_copies(self) -> int:
        """All copies of all groups."""
        return int(self._copy_offsets[-1])

    def seed(self, seed: int | None = None) -> Sequence[int | None]:
        """Seed group ``g``'s copy ``b`` with ``seed + offset_g + b`` at the next reset; each slot's seed."""
        out: list[int | None] = []
        for g, group in enumerate(self.groups):
            out.extend(group.seed(None if seed is None else int(seed) + int(self._copy_offsets[g])))
        return out

    def reset(self) -> VecEnvObs:
        """Reset every group; observations ``(num_envs, D)``."""
        obs = np.concatenate([np.asarray(g.reset()) for g in self.groups], axis=0)
        self._reset_seeds()
        self._reset_options()
        self._potential = self.potential(obs)
        return obs

    def step_wait(self) -> VecEnvStepReturn:
        """One step of every group (each resets its ended copies at once, SB3's convention)."""
        acts = self._take_actions()
        obs: list[np.ndarray] = []
        rewards, dones, infos = [], [], []
        for g, group in enumerate(self.groups):
            group.step_async(acts[self._bounds[g] : self._bounds[g + 1]])
            o, r, d, i = group.step_wait()
            obs.append(np.asarray(o))
            rewards.append(r)
            dones.append(d)
            infos.extend(i)
        reward = np.concatenate(rewards) - np.float32(self.time_penalty)
        new_obs, done = np.concatenate(obs), np.concatenate(dones)
        if self.precision_shaping > 0.0 or self.clearance_shaping > 0.0:
            after = self.potential(new_obs)
            reached = after
            if done.any():  # those slots' new observations start the next episode: the step reached the terminal one
                ended = np.flatnonzero(done)
                terminal = np.stack([infos[int(k)]["terminal_observation"] for k in ended])
                reached = after.copy()
                reached[ended] = self.potential(terminal, ended)
            before = self._potential if self._potential is not None else after
            reward = reward + (reached - before)
            self._potential = after
        return new_obs, reward.astype(np.float32), done, infos

    def potential(self, obs: np.ndarray, slots: np.ndarray | slice = slice(None)) -> np.ndarray:
        """The weighted shaping potential of observations ``(M, D)`` of the slots ``slots`` (default: every slot,
        in order) -> ``(M,)``."""
        out = np.zeros(obs.shape[0], dtype=np.float32)
        if self.precision_shaping > 0.0:
            out += np.float32(self.precision_shaping) * self.precision_potential(obs)
        if self.clearance_shaping > 0.0:
            out += np.float32(self.clearance_shaping) * self.clearance_potential(obs, slots)
        return out

    @staticmethod
    def _scales(group: BatchedFormationVecEnv) -> tuple[float, float, float]:
        """``(2 r_a, r_a, R_s)`` of a group, in its observations' unit ``L``."""
        cfg = group.engine.config
        scale = cfg.length_scale
        return 2 * cfg.spec.robot_radius / scale, cfg.spec.robot_radius / scale, cfg.spec.sensing_range / scale

    def clearance_potential(self, obs: np.ndarray, slots: np.ndarray | slice = slice(None)) -> np.ndarray:
        """``Psi(o)`` (module docstring) of observations ``(M, D)`` of the slots ``slots`` (default: every slot, in
        order) -> ``(M,)``."""
        s = self._layout.slices
        m = obs.shape[0]
        pair, radius, reach = self._pair[slots], self._radius[slots], self._reach[slots]
        robots = obs[:, s["robots"]].reshape(m, -1, 3)
        obst = obs[:, s["obstacles"]].reshape(m, -1, 4)
        walls = obs[:, s["walls"]].reshape(m, -1, 3)
        rows = (
            (np.linalg.norm(robots[..., :2], axis=-1) - pair, robots[..., 2], reach - pair),
            (np.linalg.norm(obst[..., :2], axis=-1) - obst[..., 2], obst[..., 3], reach - radius),
            (np.linalg.norm(walls[..., :2], axis=-1) - radius, walls[..., 2], reach - radius),
        )
        total = np.zeros(m)
        for clear, valid, top in rows:
            term = np.minimum(0.0, np.log(np.maximum(clear, CLEARANCE_EPS) / top))
            total += np.where(valid > 0.5, term, 0.0).sum(axis=1)
        return total.astype(np.float32)

    def precision_potential(self, obs: np.ndarray) -> np.ndarray:
        """``Phi(o) = -log(PRECISION_EPS + r(o))`` of observations ``(M, D)`` -> ``(M,)`` (module docstring)."""
        s = self._layout.slices
        m = obs.shape[0]
        errors = obs[:, s["errors"]].reshape(m, -1, 2)
        valid = obs[:, s["neighbour_valid"]] > 0.5
        r = np.where(valid, np.linalg.norm(errors, axis=-1), 0.0).max(axis=1)
        if "goal" in s:
            r = np.maximum(r, np.linalg.norm(obs[:, s["goal"]], axis=-1))
        return (-np.log(PRECISION_EPS + r)).astype(np.float32)

    def close(self) -> None:
        for g in self.groups:
            g.close()

    def get_images(self) -> Sequence[np.ndarray | None]:
        return [None] * self.n_copies

    def _where(self, indices: VecEnvIndices) -> list[tuple[int, int]]:
        """(group, slot within the group) of each requested slot."""
        out = []
        for i in self._get_indices(indices):
            g = int(np.searchsorted(self._bounds, i, side="right")) - 1
            out.append((g, int(i) - int(self._bounds[g])))
        return out

    def get_attr(self, attr_name: str, indices: VecEnvIndices = None) -> list[Any]:
        """The attribute of the engine of each requested slot's group."""
        return [getattr(self.groups[g].engine, attr_name) for g, _ in self._where(indices)]

    def set_attr(self, attr_name: str, value: Any, indices: VecEnvIndices = None) -> None:
        """Set ``attr_name`` on the engines of the requested slots' groups."""
        for g in sorted({g for g, _ in self._where(indices)}):
            setattr(self.groups[g].engine, attr_name, value)

    def env_method(
        self, method_name: str, *method_args: Any, indices: VecEnvIndices = None, **method_kwargs: Any
    ) -> list[Any]:
        """Call the method once per group of the requested slots; its result repeated for each slot."""
        results: dict[int, Any] = {}
        out = []
        for g, _ in self._where(indices):
            if g not in results:
                results[g] = getattr(self.groups[g].engine, method_name)(*method_args, **method_kwargs)
            out.append(results[g])
        return out

    def env_is_wrapped(self, wrapper_class: type[gym.Wrapper], indices: VecEnvIndices = None) -> list[bool]:
        return [False for _ in self._get_indices(indices)]
