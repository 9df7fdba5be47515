"""DAgger warm start of an SB3 actor-critic from the analytic controller, on the batched RantzerNav env.

PPO from scratch learns to go *around* clusters of obstacles and stalls in front of gaps that the paper's
controller threads (see ``baselines/README.md``). :func:`dagger` first fits the actor's mean action to a
teacher, :class:`~rantzer_envs.policies.analytic_nav.AnalyticNavPolicy`, computed from the same
observations the student gets (Ross, Gordon and Bagnell 2011): iteration 0 drives with the teacher,
iteration 1 with the teacher or the student half of the time per step, later ones with the student alone
(its mean plus Gaussian noise of std ``exp(log_std)``); every visited observation is labelled with the
teacher's action and the actor is refitted on the aggregate by mean-squared error. PPO then trains the
warm-started model on the env's reward as usual (``baselines/train.py``, hyperparameter key ``pretrain``).

The student must act on raw observations (no ``VecNormalize`` observation normalisation), as
:class:`~rantzer_envs.sb3.goal_frame.GoalFramePolicy` does.
"""

from __future__ import annotations

import dataclasses
import time
from dataclasses import dataclass
from typing import Any

import gymnasium as gym
import numpy as np
import torch as th
from stable_baselines3.common.on_policy_algorithm import OnPolicyAlgorithm

from rantzer_envs.seeding import check_training_seed
from rantzer_envs.validation import as_real, coerce_dataclass, is_int

#: Teachers :func:`dagger` accepts: ``analytic:paper`` or ``analytic:<gain>`` (a number > 0).
TEACHER_PREFIX = "analytic:"


@dataclass(frozen=True)
class PretrainConfig:
    """The ``pretrain`` block of a hyperparameter file; invalid values raise ``ValueError`` naming the key.

    Parameters
    ----------
    teacher : str
        ``"analytic:paper"`` (1.1 M m1 per scene) or ``"analytic:<k_a>"``.
    iterations : int
        DAgger iterations (``>= 1``).
    steps : int
        Env steps per row of the batched env in each iteration.
    epochs : int
        Passes over the aggregated data after each iteration.
    batch_size : int
        Minibatch size of the fit.
    learning_rate : float
        Adam step size of the fit.
    log_std : float
        Exploration noise of the student while collecting, and the policy's ``log_std`` afterwards.
    critic_steps : int
        PPO env steps with the actor frozen after the warm start (fits the value function), ``>= 0``.
    """

    teacher: str = "analytic:paper"
    iterations: int = 6
    steps: int = 256
    epochs: int = 4
    batch_size: int = 1024
    learning_rate: float = 1.0e-3
    log_std: float = -1.5
    critic_steps: int = 0

    def __post_init__(self) -> None:
        if not isinstance(self.teacher, str) or not self.teacher.startswith(TEACHER_PREFIX):
            raise ValueError(f"pretrain.teacher={self.teacher!r}: must be 'analytic:paper' or 'analytic:<k_a>'")
        gain = self.teacher[len(TEACHER_PREFIX) :]
        if gain != "paper":
            try:
                as_real(float(gain), "pretrain.teacher gain", minimum=0.0, strict=True)
            except ValueError:
                raise ValueError(
                    f"pretrain.teacher={self.teacher!r}: must be 'analytic:paper' or 'analytic:<k_a>' with k_a > 0"
                ) from None
        for name, low in (("iterations", 1), ("steps", 1), ("epochs", 1), ("batch_size", 1), ("critic_steps", 0)):
            value = getattr(self, name)
            if not is_int(value) or value < low:
                raise ValueError(f"pretrain.{name}={value!r}: must be an integer >= {low}")
        object.__setattr__(
            self, "learning_rate", as_real(self.learning_rate, "pretrain.learning_rate", minimum=0.0, strict=True)
        )
        object.__setattr__(self, "log_std", as_real(self.log_std, "pretrain.log_std"))

    @classmethod
    def coerce(cls, value: object) -> PretrainConfig:
        """A :class:`PretrainConfig`, or a mapping of some of its fields."""
        return coerce_dataclass(cls, value, "pretrain")

    @property
    def gain(self) -> str | float:
        g = self.teacher[len(TEACHER_PREFIX) :]
        return "paper" if g == "paper" else float(g)


def _actor_parameters(model: OnPolicyAlgorithm) -> list[th.nn.Parameter]:
    policy = model.policy
    return [*policy.mlp_extractor.policy_net.parameters(), *policy.action_net.parameters()]


def set_actor_trainable(model: OnPolicyAlgorithm, trainable: bool) -> None:
    """Freeze (``False``) or unfreeze the actor: its network, its output layer and ``log_std``."""
    for p in [*_actor_parameters(model), model.policy.log_std]:
        p.requires_grad_(trainable)


def _mean_actions(model: OnPolicyAlgorithm, obs: th.Tensor) -> th.Tensor:
    return model.policy.get_distribution(obs).mode()


def dagger(
    model: OnPolicyAlgorithm,
    env_id: str,
    n_envs: int,
    seed: int,
    config: PretrainConfig,
    env_kwargs: dict[str, Any] | None = None,
) -> dict[str, Any]:
    """Warm-start ``model``'s actor on the teacher by DAgger; returns a JSON-ready report.

    The data come from the native batched env ``gymnasium.make_vec(env_id, n_envs, "vector_entry_point")``
    seeded ``seed`` (row ``i``: ``seed + i``, all below the evaluation stream), observations as the env gives them.
    With the ``"paper"`` teacher the env reports each row's paper gain at every (auto-)reset
    (``report_gains``) and the teacher takes it from the infos (``AnalyticNavPolicy.update_gains``): the step
    that auto-resets a row returns the new scene's first observation together with its gain.
    """
    from rantzer_envs.policies.analytic_nav import AnalyticNavPolicy

    seed = check_training_seed(seed, n_envs)  # the warm start trains too: never on evaluation seeds
    t0 = time.perf_counter()
    kwargs = dict(env_kwargs or {})
    per_scene = isinstance(config.gain, str)
    if per_scene:
        kwargs["report_gains"] = tuple(dict.fromkeys([*kwargs.get("report_gains", ()), config.gain]))
    env = gym.make_vec(env_id, num_envs=n_envs, vectorization_mode="vector_entry_point", **kwargs)
    base: Any = env.unwrapped
    obs, info = env.reset(seed=seed)
    cfg = base.config
    k_a = 1.0 if per_scene else float(config.gain)
    scene = base.scene_at(0)
    teacher = AnalyticNavPolicy(
        base.layout, scene.repulsion, k_a, cfg.v_max, dt=cfg.dt, robot_radius=scene.robot_radius
    )
    if per_scene:
        teacher.update_gains(info, str(config.gain))
    rng = np.random.default_rng(seed)
    params = _actor_parameters(model)
    optimizer = th.optim.Adam(params, lr=config.learning_rate)
    noise = float(np.exp(config.log_std))
    data_obs: list[np.ndarray] = []
    data_act: list[np.ndarray] = []
    report: list[dict[str, Any]] = []
    model.policy.set_training_mode(False)
    for it in range(config.iterations):
        beta = 1.0 if it == 0 else (0.5 if it == 1 else 0.0)
        successes = episodes = 0
        for _ in range(config.steps):
            label = teacher.predict(obs)[0]
            with th.no_grad():
                student = _mean_actions(model, th.as_tensor(obs)).numpy()
            student = student + noise * rng.standard_normal(student.shape)
            drive = np.where((rng.random(n_envs) < beta)[:, None], label, student)
            data_obs.append(obs.copy())
            data_act.append(label.astype(np.float32))
            obs, _, term, trunc, info = env.step(drive.astype(np.float32))
            if per_scene:  # the rows this step auto-reset now hold a new scene: its gain is in the infos
                teacher.update_gains(info, str(config.gain))
            ended = term | trunc
            episodes += int(ended.sum())
            successes += int(np.sum(info["is_success"] & ended))
        all_obs = th.as_tensor(np.concatenate(data_obs))
        all_act = th.as_tensor(np.concatenate(data_act))
        losses = []
        model.policy.set_training_mode(True)
        for _ in range(config.epochs):
            order = th.as_tensor(rng.permutation(all_obs.shape[0]))
            for start in range(0, all_obs.shape[0], config.batch_size):
                idx = order[start : start + config.batch_size]
                loss = ((_mean_actions(model, all_obs[idx]) - all_act[idx]) ** 2).sum(dim=1).mean()
                optimizer.zero_grad()
                loss.backward()
                optimizer.step()
                losses.append(float(loss.detach()))
        model.policy.set_training_mode(False)
        report.append(
            {
                "iteration": it,
                "teacher_fraction": beta,
                "samples": int(all_obs.shape[0]),
                "episodes_ended": episodes,
                "success_rate_while_collecting": successes / episodes if episodes else None,
                "final_loss": float(np.mean(losses[-10:])),
            }
        )
    with th.no_grad():
        model.policy.log_std.fill_(config.log_std)
    env.close()
    return {
        "config": dataclasses.asdict(config),
        "env_steps": config.iterations * config.steps * n_envs,
        "wall_time_s": round(time.perf_counter() - t0, 1),
        "iterations": report,
    }
