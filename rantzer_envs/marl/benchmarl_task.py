"""formation_v1 as a BenchMARL task: :class:`FormationV1Task` (the tasks) and :class:`FormationV1Class`.

Each task is a YAML file shipped with the package (``rantzer_envs/marl/conf/formation_v1/<task>.yaml``): the
keyword arguments of ``formation_v1.parallel_env`` (``max_cycles`` included, BenchMARL's evaluation horizon).
BenchMARL builds the env with :meth:`FormationV1Class.get_env_fun`: one
:class:`~rantzer_envs.marl.torchrl_env.FormationTorchRLEnv` of ``num_envs`` copies stepped together (so BenchMARL
need not wrap it in a ``SerialEnv``). Use it as BenchMARL's own tasks::

    from benchmarl.algorithms import MappoConfig
    from benchmarl.experiment import Experiment, ExperimentConfig
    from benchmarl.models.mlp import MlpConfig
    from rantzer_envs.marl.benchmarl_task import FormationV1Task

    experiment = Experiment(
        task=FormationV1Task.SQUARE.get_from_yaml(),
        algorithm_config=MappoConfig.get_from_yaml(),
        model_config=MlpConfig.get_from_yaml(),
        critic_model_config=MlpConfig.get_from_yaml(),
        seed=0,
        config=ExperimentConfig.get_from_yaml(),
    )
    experiment.run()

The actions are continuous only. The critic of MAPPO gets the global ``state`` (:meth:`state_spec`); the
per-robot ``("agents", "info", "collision")`` flags are logged by BenchMARL with the other infos.
"""

from __future__ import annotations

import copy
from collections.abc import Callable
from pathlib import Path
from typing import Any

from benchmarl.environments.common import Task, TaskClass
from benchmarl.utils import DEVICE_TYPING
from torchrl.data import Composite
from torchrl.envs import EnvBase

from rantzer_envs.marl.torchrl_env import GROUP, FormationTorchRLEnv

#: The folder of the tasks' YAML files (package data).
CONF_DIR = Path(__file__).resolve().parent / "conf" / "formation_v1"


def load_task_config(path: str | Path) -> dict[str, Any]:
    """The mapping of a task YAML file (the ``formation_v1.parallel_env`` keyword arguments).

    Raises ``ValueError`` naming the file if it does not hold a mapping.
    """
    import yaml

    with open(path, encoding="utf-8") as f:
        data = yaml.safe_load(f)
    if not isinstance(data, dict):
        raise ValueError(f"task config {str(path)!r}: must be a mapping of formation_v1 arguments, got {data!r}")
    return dict(data)


def formation_env(env: EnvBase) -> FormationTorchRLEnv:
    """The :class:`FormationTorchRLEnv` under BenchMARL's ``TransformedEnv`` wrappers (``base_env`` chain)."""
    current: Any = env
    while not isinstance(current, FormationTorchRLEnv):
        if not hasattr(current, "base_env") or current.base_env is current:
            raise TypeError(f"env: {type(env).__name__} does not wrap a FormationTorchRLEnv")
        current = current.base_env
    return current


class FormationV1Class(TaskClass):
    """The BenchMARL ``TaskClass`` of formation_v1 (its ``config``: ``formation_v1.parallel_env`` arguments)."""

    def get_env_fun(
        self,
        num_envs: int,
        continuous_actions: bool,
        seed: int | None,
        device: DEVICE_TYPING,
    ) -> Callable[[], EnvBase]:
        """``() -> FormationTorchRLEnv(num_envs, seed=seed, device=device, **config)``."""
        if not continuous_actions:
            raise ValueError("continuous_actions=False: formation_v1 has continuous actions only")
        config = copy.deepcopy(self.config)
        return lambda: FormationTorchRLEnv(num_envs=num_envs, seed=seed, device=device, **config)

    def supports_continuous_actions(self) -> bool:
        return True

    def supports_discrete_actions(self) -> bool:
        return False

    def has_render(self, env: EnvBase) -> bool:
        return False

    def max_steps(self, env: EnvBase) -> int:
        """The evaluation horizon: the env's ``max_cycles``."""
        return int(formation_env(env).engine.config.max_cycles)

    def group_map(self, env: EnvBase) -> dict[str, list[str]]:
        return dict(formation_env(env).group_map)

    def observation_spec(self, env: EnvBase) -> Composite:
        """The per-robot observations, ``(N, D)`` under ``("agents", "observation")``."""
        spec = env.full_observation_spec_unbatched.clone()
        del spec["state"]
        del spec[(GROUP, "info")]
        return spec

    def info_spec(self, env: EnvBase) -> Composite | None:
        """The per-robot infos under ``("agents", "info")``."""
        spec = env.full_observation_spec_unbatched.clone()
        del spec["state"]
        del spec[(GROUP, "observation")]
        return spec

    def state_spec(self, env: EnvBase) -> Composite | None:
        """The global state ``(S,)`` (for centralised critics)."""
        return Composite({"state": env.full_observation_spec_unbatched["state"].clone()})

    def action_spec(self, env: EnvBase) -> Composite:
        return env.full_action_spec_unbatched

    def action_mask_spec(self, env: EnvBase) -> Composite | None:
        return None

    @staticmethod
    def env_name() -> str:
        return "formation_v1"


class FormationV1Task(Task):
    """The formation_v1 tasks; each loads ``conf/formation_v1/<name>.yaml`` of this package.

    ``SQUARE``: the paper's task (reach the square anywhere) among 8 random obstacles; ``GOAL``: a random shape of
    6 robots sent in formation to a goal across a random obstacle field.
    """

    SQUARE = None
    GOAL = None

    @staticmethod
    def associated_class() -> type[TaskClass]:
        return FormationV1Class

    def get_from_yaml(self, path: str | None = None) -> TaskClass:
        """The task with its YAML config (``path``, by default the file shipped with the package)."""
        file = CONF_DIR / f"{self.name.lower()}.yaml" if path is None else Path(path)
        return self.get_task(config=load_task_config(file))
