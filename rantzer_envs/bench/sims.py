"""Env adapters of the benchmark: reset a batch of suite episodes, step it, report what the tracker needs.

Every adapter's ``step`` returns a :class:`Step` (observations, positions, flags, clearance, goal distance
of the ``B`` episodes, with ``R`` robots per episode: 1 for navigation) and ``reset`` a :class:`Start`.

* :class:`NavBatchSim` - ``B`` navigation episodes in one native batched ``RantzerNavVectorEnv``;
* :class:`NavSingleSim` - one navigation episode at a time in a single ``RantzerNavEnv``;
* :class:`FormationSim` - one formation episode in the PettingZoo parallel env (a row per agent).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any, NamedTuple

import numpy as np
from numpy.typing import NDArray

from rantzer_envs.bench.episodes import EnvArgs, Episode
from rantzer_envs.core.profile import FloatArray
from rantzer_envs.envs.nav.config import NavConfig
from rantzer_envs.scenes.model import FormationSpec, NavScene

BoolArray = NDArray[np.bool_]


class Start(NamedTuple):
    """The first state of ``B`` episodes."""

    obs: np.ndarray  #: observations, shape (B, D)
    positions: FloatArray  #: robot positions, shape (B, R, 2)
    clearance: FloatArray  #: surface distance to the nearest obstacle, wall or robot, shape (B,)
    distance: FloatArray  #: goal distance (formation: the largest edge error), shape (B,)


class Step(NamedTuple):
    """What one env step of ``B`` episodes tells the tracker."""

    obs: np.ndarray  #: observations, shape (B, D)
    positions: FloatArray  #: robot positions, shape (B, R, 2)
    success: BoolArray  #: the env reports ``is_success``, shape (B,)
    collision: BoolArray  #: the env reports a collision, shape (B,)
    truncated: BoolArray  #: the env truncated the episode, shape (B,)
    clearance: FloatArray  #: shape (B,)
    distance: FloatArray  #: shape (B,)
    reward: FloatArray  #: the env's reward (formation: the mean over agents), shape (B,)


#: RantzerNav's default ``dt``: navigation step budgets and windows are counted at it.
NAV_REFERENCE_DT = float(NavConfig().dt)


def _flags(value: Any, rows: int) -> BoolArray:
    return np.asarray(value, dtype=bool).reshape(rows)


class NavSingleSim:
    """One navigation episode at a time, in a single :class:`~rantzer_envs.envs.nav.single.RantzerNavEnv`.

    The env is built with the episodes' ``env_scene`` (as :class:`NavBatchSim`'s), so a policy stepped one env
    at a time senses what a batched one does: the sensing range and the observation bound of a fixed scene are
    that scene's, and a large scene (``forest``) fits.
    """

    def __init__(self, env_args: EnvArgs = (), scene: NavScene | None = None) -> None:
        from rantzer_envs.envs.nav.single import RantzerNavEnv

        self.env = RantzerNavEnv(scene=scene, **dict(env_args))
        self.dt = float(self.env.config.dt)
        self.reference_dt = NAV_REFERENCE_DT
        self.v_max = float(self.env.config.v_max)

    def reset(self, episode: Episode) -> Start:
        """``(obs (1, D), positions (1, 1, 2), clearance (1,), distance (1,))`` of a new episode."""
        obs, info = self.env.reset(seed=episode.seed, options={"scene": episode.env_scene})
        pos = self.env.position.reshape(1, 1, 2)
        return Start(obs[None], pos, np.array([info["clearance"]]), np.array([info["distance"]]))

    def step(self, actions: np.ndarray) -> Step:
        obs, reward, terminated, truncated, info = self.env.step(np.asarray(actions[0], dtype=np.float32))
        del terminated
        return Step(
            obs[None],
            self.env.position.reshape(1, 1, 2),
            np.array([bool(info["is_success"])]),
            np.array([bool(info["collision"])]),
            np.array([bool(truncated)]),
            np.array([float(info["clearance"])]),
            np.array([float(info["distance"])]),
            np.array([float(reward)]),
        )


class NavBatchSim:
    """``B`` navigation episodes that share an ``env_scene`` as the rows of one native batched env.

    Row ``b`` is reset with its episode's seed, so it holds the scene and start a single env has after
    ``reset(seed=...)`` (the batched env's contract).
    """

    def __init__(self, episodes: Sequence[Episode], env_args: EnvArgs = ()) -> None:
        from rantzer_envs.envs.nav.vector import RantzerNavVectorEnv

        scenes = {e.env_scene for e in episodes}
        if len(scenes) != 1:
            raise ValueError("NavBatchSim: the episodes of one batch must share their env_scene")
        self.rows = len(episodes)
        self.episodes = list(episodes)
        self.env = RantzerNavVectorEnv(num_envs=self.rows, scene=episodes[0].env_scene, **dict(env_args))
        self.dt = float(self.env.config.dt)
        self.reference_dt = NAV_REFERENCE_DT
        self.v_max = float(self.env.config.v_max)

    def reset(self) -> Start:
        """``(obs (B, D), positions (B, 1, 2), clearance (B,), distance (B,))``."""
        obs, info = self.env.reset(seed=[e.seed for e in self.episodes])
        pos = self.env.positions.reshape(self.rows, 1, 2)
        return Start(
            obs,
            pos,
            np.asarray(info["clearance"], dtype=np.float64),
            np.asarray(info["distance"], dtype=np.float64),
        )

    def step(self, actions: np.ndarray) -> Step:
        obs, reward, _terminated, truncated, info = self.env.step(np.asarray(actions, dtype=np.float32))
        return Step(
            obs,
            self.env.positions.reshape(self.rows, 1, 2),
            _flags(info["is_success"], self.rows),
            _flags(info["collision"], self.rows),
            _flags(truncated, self.rows),
            np.asarray(info["clearance"], dtype=np.float64).reshape(self.rows),
            np.asarray(info["distance"], dtype=np.float64).reshape(self.rows),
            np.asarray(reward, dtype=np.float64).reshape(self.rows),
        )


class FormationSim:
    """One formation episode in :class:`~rantzer_envs.envs.formation.env.FormationEnv`; agents are the rows."""

    def __init__(
        self,
        spec: FormationSpec,
        random_start: bool,
        max_steps: int,
        env_args: EnvArgs = (),
    ) -> None:
        from rantzer_envs.envs.formation.env import FormationEnv

        start = "random" if random_start else "spec"
        self.env = FormationEnv(formation=spec, start=start, max_cycles=max_steps, **dict(env_args))
        self.spec = spec
        self.dt = float(self.env.config.dt)
        self.reference_dt = self.dt  # formation budgets are in the env's own steps
        self.v_max = float(self.env.config.v_max)
        self.agents = list(self.env.possible_agents)

    def _clearance(self) -> FloatArray:
        from scipy.spatial import cKDTree

        q = self.env.q
        dist = np.asarray(cKDTree(q).query(q, k=2)[0], dtype=np.float64)
        return np.array([float(np.min(dist[:, 1])) - 2.0 * self.spec.robot_radius])

    def edge_error(self) -> float:
        """The largest ``|q_i - q_j - c_ij|`` now."""
        return float(np.max(self.env.edge_errors()))

    def reset(self, episode: Episode) -> Start:
        obs, _infos = self.env.reset(seed=episode.seed)
        stacked = np.stack([obs[a] for a in self.agents])
        return Start(stacked, self.env.q[None].copy(), self._clearance(), np.array([self.edge_error()]))

    def step(self, actions: np.ndarray) -> Step:
        act = {a: np.asarray(actions[k], dtype=np.float32) for k, a in enumerate(self.agents)}
        obs, rewards, _term, trunc, infos = self.env.step(act)
        first = self.agents[0]
        stacked = np.stack([obs[a] for a in self.agents])
        return Step(
            stacked,
            self.env.q[None].copy(),
            np.array([bool(infos[first]["is_success"])]),
            np.array([bool(infos[first]["collision"])]),
            np.array([bool(trunc[first])]),
            self._clearance(),
            np.array([self.edge_error()]),
            np.array([float(np.mean([rewards[a] for a in self.agents]))]),
        )


def nav_start_goal(scene: NavScene) -> tuple[FloatArray, FloatArray]:
    """``(start (2,), goal (2,))`` of a navigation scene that has its start."""
    assert scene.start is not None
    return np.asarray(scene.start, dtype=np.float64), np.asarray(scene.goal, dtype=np.float64)
