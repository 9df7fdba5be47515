"""A tiny two-agent PettingZoo ParallelEnv used to test the SB3 adapters without the real envs."""

from __future__ import annotations

from typing import Any, ClassVar

import numpy as np
from gymnasium import spaces
from pettingzoo.utils.env import ParallelEnv


class LineTeamEnv(ParallelEnv):
    """Agents on a line: ``x_i += 0.1 a_i``; the team terminates when ``mean(x) > 0.5``.

    Observation of agent i: ``[x_i, t / max_steps]`` (shape (2,)); action in ``[-1, 1]`` (shape (1,));
    reward ``-|x_i|``; truncation when ``t == max_steps``. ``split_end=True`` makes agent 0 alone
    terminate at its first step (an invalid env for the adapter).
    """

    metadata: ClassVar[dict[str, Any]] = {"name": "line_team_v0", "render_modes": []}

    def __init__(self, n_agents: int = 2, max_steps: int = 12, split_end: bool = False) -> None:
        self.possible_agents = [f"agent_{i}" for i in range(n_agents)]
        self.agents = list(self.possible_agents)
        self.max_steps = max_steps
        self.render_mode: str | None = None
        self.split_end = split_end
        self.n_resets = 0
        self._obs_space = spaces.Box(-10.0, 10.0, shape=(2,), dtype=np.float32)
        self._act_space = spaces.Box(-1.0, 1.0, shape=(1,), dtype=np.float32)
        self._rng = np.random.default_rng()
        self._x = np.zeros(n_agents)
        self._t = 0

    def observation_space(self, agent: str) -> spaces.Box:
        return self._obs_space

    def action_space(self, agent: str) -> spaces.Box:
        return self._act_space

    def _obs(self) -> dict[str, np.ndarray]:
        t = self._t / self.max_steps
        return {a: np.array([self._x[i], t], dtype=np.float32) for i, a in enumerate(self.possible_agents)}

    def reset(self, seed: int | None = None, options: dict[str, Any] | None = None) -> tuple[dict, dict]:
        if seed is not None:
            self._rng = np.random.default_rng(seed)
        self.agents = list(self.possible_agents)
        self._x = self._rng.uniform(-0.4, 0.4, size=len(self.possible_agents))
        if options and "x0" in options:
            self._x[:] = float(options["x0"])
        self._t = 0
        self.n_resets += 1
        return self._obs(), {a: {"reset": True} for a in self.agents}

    def step(self, actions: dict[str, np.ndarray]) -> tuple[dict, dict, dict, dict, dict]:
        for i, a in enumerate(self.possible_agents):
            self._x[i] += 0.1 * float(np.clip(actions[a], -1.0, 1.0)[0])
        self._t += 1
        term_all = bool(self._x.mean() > 0.5)
        trunc_all = self._t >= self.max_steps
        obs = self._obs()
        rewards = {a: -abs(float(self._x[i])) for i, a in enumerate(self.possible_agents)}
        terms = {a: term_all for a in self.possible_agents}
        truncs = {a: trunc_all for a in self.possible_agents}
        if self.split_end:
            terms[self.possible_agents[0]] = True
        infos = {a: {"is_success": term_all, "t": self._t} for a in self.possible_agents}
        if term_all or trunc_all:
            self.agents = []
        return obs, rewards, terms, truncs, infos
