"""The batched formation_v1 as a TorchRL ``EnvBase``: ``batch_size=[B]``, the agents in one group, as VMAS has them.

:class:`FormationTorchRLEnv` wraps ``formation_v1.batched_env(num_envs=B, autoreset=False, ...)`` (numpy, or
the compiled kernels) and converts its arrays to tensors. The keys, with TorchRL's batch dimension ``B`` first
(``N`` robots, ``D`` per-robot observation entries, ``S`` state entries):

================================  ==============  ==========================================================
key                               shape           content
================================  ==============  ==========================================================
``("agents", "observation")``     ``(B, N, D)``   each robot's local observation (the env's ``layout``)
``("agents", "action")``          ``(B, N, 2)``   velocity commands in ``[-1, 1]`` (clipped by the env)
``("agents", "reward")``          ``(B, N, 1)``   each robot's reward
``("agents", "info", "collision")`` ``(B, N)``    whether the robot was held back by a contact this step
``"state"``                       ``(B, S)``      the global state (``env.state()``), for centralised critics
``"done"``, ``"terminated"``,     ``(B, 1)``      the team's episode end (the robots of a copy end together)
``"truncated"``
================================  ==============  ==========================================================

The agent group is ``"agents"`` (``env.group_map``), as in TorchRL's ``VmasEnv``, so that BenchMARL and TorchRL's
multi-agent examples take the env as they take VMAS. Copies that ended are reset by TorchRL through the
``"_reset"`` mask (a partial reset: :meth:`FormationTorchRLEnv._reset` calls the engine's ``reset_rows``).
Seeding: after ``env.set_seed(s)`` (or ``seed=s``), the next full reset plays, in row ``b``, the episode
``formation_v1.parallel_env(...).reset(seed=s + b)`` plays; later resets continue each row's random stream.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import torch
from tensordict import TensorDict, TensorDictBase
from torchrl.data import Bounded, Categorical, Composite, Unbounded
from torchrl.envs import EnvBase

from rantzer_envs import formation_v1
from rantzer_envs.validation import is_int

#: The name of the one agent group (TorchRL's VMAS convention).
GROUP = "agents"


class FormationTorchRLEnv(EnvBase):
    """formation_v1, batched, as a TorchRL env (see the module docstring for its keys).

    Parameters
    ----------
    num_envs : int
        ``B``, the number of copies stepped together (>= 1).
    device : str or torch.device
        Where the tensors are put (the engine steps on the CPU).
    seed : int or None
        If given, :meth:`set_seed` is called with it.
    kernels : {"auto", "numpy", "numba"}
        The engine's step kernels (``"auto"``: compiled when numba imports).
    **env_kwargs
        The arguments of ``formation_v1.parallel_env`` (formation, obstacles, task, max_cycles, ...).
    """

    def __init__(
        self,
        num_envs: int = 1,
        device: str | torch.device = "cpu",
        seed: int | None = None,
        kernels: str = "auto",
        **env_kwargs: Any,
    ) -> None:
        if not is_int(num_envs) or int(num_envs) < 1:
            raise ValueError(f"num_envs={num_envs!r}: must be an integer >= 1")
        self.engine = formation_v1.batched_env(num_envs=int(num_envs), kernels=kernels, autoreset=False, **env_kwargs)
        super().__init__(batch_size=torch.Size([int(num_envs)]), device=device)
        self.env_kwargs = dict(env_kwargs)
        self.agent_names: list[str] = list(self.engine.possible_agents)
        self.group_map: dict[str, list[str]] = {GROUP: list(self.agent_names)}
        self._pending_seed: int | None = None
        self._make_specs()
        if seed is not None:
            self.set_seed(seed)

    # -- specs ---------------------------------------------------------------------------------------
    def _make_specs(self) -> None:
        n = self.engine.num_agents
        obs_dim = int(self.engine.single_observation_space.shape[0])
        state_dim = int(self.engine.state_space.shape[0])
        act = self.engine.single_action_space
        agents = torch.Size([n])
        self.full_observation_spec_unbatched = Composite(
            {
                GROUP: Composite(
                    {
                        "observation": Unbounded(shape=(n, obs_dim), dtype=torch.float32, device=self.device),
                        "info": Composite(
                            {"collision": Categorical(n=2, shape=agents, dtype=torch.bool, device=self.device)},
                            shape=agents,
                        ),
                    },
                    shape=agents,
                ),
                "state": Unbounded(shape=(state_dim,), dtype=torch.float32, device=self.device),
            }
        )
        self.full_action_spec_unbatched = Composite(
            {
                GROUP: Composite(
                    {
                        "action": Bounded(
                            low=torch.as_tensor(np.broadcast_to(act.low, (n, 2)).copy()),
                            high=torch.as_tensor(np.broadcast_to(act.high, (n, 2)).copy()),
                            shape=(n, 2),
                            dtype=torch.float32,
                            device=self.device,
                        )
                    },
                    shape=agents,
                )
            }
        )
        self.full_reward_spec_unbatched = Composite(
            {GROUP: Composite({"reward": Unbounded(shape=(n, 1), device=self.device)}, shape=agents)}
        )
        flag = Categorical(n=2, shape=(1,), dtype=torch.bool, device=self.device)
        self.full_done_spec_unbatched = Composite({"done": flag, "terminated": flag.clone(), "truncated": flag.clone()})

    # -- TorchRL's hooks -----------------------------------------------------------------------------
    def _set_seed(self, seed: int | None) -> None:
        """The next full reset plays the episodes of ``seed + b`` in row ``b``."""
        self._pending_seed = None if seed is None else int(seed)

    def _reset(self, tensordict: TensorDictBase | None = None, **kwargs: Any) -> TensorDictBase:
        mask = None
        if tensordict is not None and "_reset" in tensordict.keys():
            mask = tensordict.get("_reset").reshape(self.batch_size).cpu().numpy().astype(bool)
        if mask is None or mask.all():
            obs, _ = self.engine.reset(seed=self._pending_seed)
            self._pending_seed = None
        else:
            obs = self.engine.reset_rows(mask)
        b, n = self.batch_size[0], self.engine.num_agents
        none = np.zeros((b, 1), dtype=bool)
        return self._output(obs, None, np.zeros((b, n), dtype=bool), none, none)

    def _step(self, tensordict: TensorDictBase) -> TensorDictBase:
        actions = tensordict.get((GROUP, "action")).detach().cpu().numpy()
        obs, rewards, terminated, truncated, infos = self.engine.step(actions)
        return self._output(obs, rewards, infos["collision"], terminated[:, None], truncated[:, None])

    def _output(
        self,
        obs: np.ndarray,
        rewards: np.ndarray | None,
        collision: np.ndarray,
        terminated: np.ndarray,
        truncated: np.ndarray,
    ) -> TensorDict:
        """The tensordict of one reset or step: ``obs`` ``(B, N, D)``, ``rewards`` ``(B, N)`` (None at a reset),
        ``collision`` ``(B, N)``, ``terminated``/``truncated`` ``(B, 1)``."""
        dev = self.device
        group: dict[str, Any] = {
            "observation": _tensor(obs, np.float32, dev),
            "info": TensorDict(
                {"collision": _tensor(collision, np.bool_, dev)}, batch_size=(*self.batch_size, self.engine.num_agents)
            ),
        }
        if rewards is not None:
            group["reward"] = _tensor(np.asarray(rewards)[..., None], np.float32, dev)
        term = _tensor(terminated, np.bool_, dev)
        trunc = _tensor(truncated, np.bool_, dev)
        source = {
            GROUP: TensorDict(group, batch_size=(*self.batch_size, self.engine.num_agents), device=dev),
            "state": _tensor(self.engine.state(), np.float32, dev),
            "done": term | trunc,
            "terminated": term,
            "truncated": trunc,
        }
        return TensorDict(source, batch_size=self.batch_size, device=dev)


def _tensor(array: Any, dtype: type[np.generic], device: torch.device | str | None) -> torch.Tensor:
    """A new tensor holding a copy of ``array`` as ``dtype`` (the engine may reuse its output arrays)."""
    return torch.from_numpy(np.array(array, dtype=dtype, copy=True)).to(device)
