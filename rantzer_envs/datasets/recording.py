"""Record a policy spec on a suite into a Minari dataset with ``minari.DataCollector``.

The dataset holds, per step, the env's observation (the obstacle table, or lidar ranges with
``observation="lidar"``), the action the policy sent, the reward, ``terminated`` / ``truncated`` exactly as the
env returned them, and the infos ``is_success``, ``collision`` and ``distance``. Its env spec (the id and every
keyword the env was made with) lets ``dataset.recover_environment()`` rebuild the env, and
``recover_environment(eval_env=True)`` the evaluation env. The metadata key ``"rantzer"`` carries the policy
spec, the suite, the seeds, the analytic gain ``k_a`` of every episode (None for learned and random policies)
and every episode's outcome. With ``action_noise > 0`` the env is stepped with perturbed actions and the
policy's own are kept as labels (``infos["expert_action"]``, :mod:`rantzer_envs.datasets.noise`).
"""

from __future__ import annotations

import contextlib
import math
import os
import re
import warnings
from collections.abc import Iterator, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

from rantzer_envs.datasets.bench_adapter import BenchPlan, resolve_bench
from rantzer_envs.datasets.extra import require_minari
from rantzer_envs.datasets.noise import EXPERT_ACTION, ActionNoise, ExpertActionLabel, check_action_noise

#: The env datasets are recorded on by default.
DEFAULT_ENV_ID = "RantzerNav-v1"
#: Observation modes a dataset can hold.
OBSERVATIONS = ("table", "lidar")
#: Infos recorded at every step.
RECORDED_INFOS = ("is_success", "collision", "distance")
#: Namespace of the default dataset ids.
NAMESPACE = "rantzer"
#: Author field of the datasets this package writes.
AUTHOR = "rantzer_envs"


def policy_slug(policy: str) -> str:
    """The policy's part of a dataset id: ``analytic:safe`` -> ``analytic-safe``, ``sb3:PPO:m/bc.zip`` -> ``sb3-ppo-bc``

    Characters other than ``a-z0-9`` become ``-`` (Minari ids allow ``[-_\\w]``).
    """
    head, _, rest = policy.partition(":")
    if head == "sb3":
        algo, _, path = rest.partition(":")
        policy = f"sb3-{algo}-{Path(path).stem}"
    slug = re.sub(r"[^a-z0-9]+", "-", policy.lower()).strip("-")
    return slug or "policy"


def default_dataset_id(suite: str, policy: str, version: int = 0) -> str:
    """``rantzer/nav-<suite>/<policy>-v<version>``, the Minari form ``namespace/name-vN``."""
    return f"{NAMESPACE}/nav-{suite}/{policy_slug(policy)}-v{version}"


@contextlib.contextmanager
def datasets_root(out: str | os.PathLike[str] | None) -> Iterator[Path]:
    """Point ``MINARI_DATASETS_PATH`` at ``out`` for the duration (unchanged when ``out`` is None)."""
    old = os.environ.get("MINARI_DATASETS_PATH")
    if out is not None:
        os.environ["MINARI_DATASETS_PATH"] = str(Path(out).resolve())
    try:
        root = os.environ.get("MINARI_DATASETS_PATH") or str(Path("~/.minari/datasets").expanduser())
        yield Path(root)
    finally:
        if out is not None:
            if old is None:
                os.environ.pop("MINARI_DATASETS_PATH", None)
            else:
                os.environ["MINARI_DATASETS_PATH"] = old


class RecordedInfos:
    """Minari step-data callback: the step as the env returned it, with only :data:`RECORDED_INFOS` kept."""

    def __call__(
        self,
        env: gym.Env,
        obs: Any,
        info: dict[str, Any],
        action: Any = None,
        rew: Any = None,
        terminated: Any = None,
        truncated: Any = None,
    ) -> dict[str, Any]:
        kept: dict[str, Any] = {
            "is_success": bool(info["is_success"]),
            "collision": bool(info["collision"]),
            "distance": float(info["distance"]),
        }
        if EXPERT_ACTION in info:  # recording with action noise (rantzer_envs.datasets.noise)
            kept[EXPERT_ACTION] = info[EXPERT_ACTION]
        return {
            "action": action,
            "observation": obs,
            "reward": rew,
            "terminated": terminated,
            "truncated": truncated,
            "info": kept,
        }


@dataclass(frozen=True)
class EpisodeRecord:
    """What one recorded episode did: its seed, analytic gain (or None), steps and outcome."""

    seed: int
    gain: float | None
    steps: int
    outcome: str


def _check_inputs(observation: str, max_episode_steps: int | None) -> None:
    if observation not in OBSERVATIONS:
        raise ValueError(f"observation={observation!r}: must be one of {', '.join(OBSERVATIONS)}")
    if max_episode_steps is not None and (
        isinstance(max_episode_steps, bool) or not isinstance(max_episode_steps, int) or max_episode_steps < 1
    ):
        raise ValueError(f"max_episode_steps={max_episode_steps!r}: must be an integer >= 1 or None")


def _check_dataset_id(dataset_id: str) -> None:
    from minari.dataset.minari_dataset import parse_dataset_id
    from minari.storage.datasets_root_dir import get_dataset_path

    try:
        parse_dataset_id(dataset_id)
    except (ValueError, TypeError):  # TypeError: minari's parser on an id without -vN
        raise ValueError(
            f"dataset_id={dataset_id!r}: must have the Minari form namespace/name-vN (e.g. rantzer/nav-random/x-v0)"
        ) from None
    path = get_dataset_path(dataset_id)
    if path.exists():
        raise ValueError(f"dataset_id={dataset_id!r}: a dataset already exists at {str(path)!r}; choose another id")


def make_envs(
    env_id: str,
    observation: str = "table",
    max_episode_steps: int | None = None,
    env_kwargs: Mapping[str, Any] | None = None,
) -> tuple[gym.Env, gym.Env | None]:
    """``(recorded, twin)``: the env whose observations are stored and, for lidar, the table env the policy acts on."""
    kwargs = dict(env_kwargs or {})
    if "observation_mode" in kwargs:
        raise ValueError("env_kwargs: set the observation with observation='table' or 'lidar', not observation_mode")
    limit: dict[str, Any] = {} if max_episode_steps is None else {"max_episode_steps": max_episode_steps}
    try:
        spec = gym.spec(env_id)
    except gym.error.Error:
        known = ", ".join(sorted(k for k in gym.registry if k.startswith("RantzerNav")))
        raise ValueError(f"env_id={env_id!r}: not a registered env; RantzerNav ids: {known}") from None
    mode: dict[str, Any] = {} if observation == "table" else {"observation_mode": observation}
    recorded = gym.make(spec.id, **limit, **kwargs, **mode)
    # the policy always acts on the table observation: a lidar dataset steps a table twin in lockstep
    twin = None if observation == "table" else gym.make(spec.id, **limit, **kwargs)
    return recorded, twin


def run_episode(env: Any, twin: Any, plan: BenchPlan, k: int, noise: ActionNoise | None = None) -> EpisodeRecord:
    """Step episode ``k`` of ``plan`` in ``env`` (a ``DataCollector`` or a bare env) to its end.

    ``twin``: None, or a table-observation env stepped in lockstep that the policy acts on (lidar datasets).
    ``noise``: step with the perturbed action, the policy's own becoming the step's ``expert_action`` label.
    """
    planned = plan.episodes[k]
    if noise is not None:
        noise.start(planned.seed)
    obs, _ = env.reset(seed=planned.seed, options=planned.options)
    acting = env
    if twin is not None:
        obs, _ = twin.reset(seed=planned.seed, options=planned.options)
        acting = twin
    act, gain = plan.actor(planned, acting)
    steps = 0
    while True:
        action = np.asarray(act(obs), dtype=np.float32)
        if not np.all(np.isfinite(action)):
            raise ValueError(f"policy {plan.policy!r}: returned a non-finite action on seed {planned.seed}")
        if noise is not None:
            action = noise.perturb(action)
        obs, _, terminated, truncated, info = env.step(action)
        if twin is not None:
            obs, _, t2, tr2, _ = twin.step(action)
            if (t2, tr2) != (terminated, truncated) or not np.array_equal(
                twin.unwrapped.position, env.unwrapped.position
            ):
                raise RuntimeError(f"seed {planned.seed}: the table twin left the recorded env at step {steps}")
        steps += 1
        if terminated or truncated:
            outcome = "success" if info["is_success"] else "collision" if info["collision"] else "timeout"
            return EpisodeRecord(planned.seed, gain, steps, outcome if terminated else "timeout")


def open_collector(minari: Any, recorded: gym.Env) -> Any:
    """``minari.DataCollector`` over ``recorded``, keeping the infos of :data:`RECORDED_INFOS`."""
    return minari.DataCollector(recorded, step_data_callback=RecordedInfos, record_infos=True)


def save_dataset(
    collector: Any,
    plan: BenchPlan,
    dataset_id: str,
    env_id: str,
    observation: str,
    records: list[EpisodeRecord],
    description: str | None = None,
    action_noise: float = 0.0,
) -> Any:
    """Write the collected episodes as ``dataset_id`` with the env spec, an eval env and the ``"rantzer"`` metadata."""
    recorded = collector.env
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", message="`author_email` is set to None")  # the package has none
        dataset = collector.create_dataset(
            dataset_id=dataset_id,
            eval_env=recorded.spec,
            algorithm_name=plan.policy,
            author=AUTHOR,
            code_permalink="rantzer_envs.datasets.record_dataset",
            description=description or _description(plan, env_id, observation, action_noise),
            requirements=[f"rantzer-envs=={_version()}"],
        )
    dataset.storage.update_metadata({"rantzer": _metadata(plan, env_id, observation, records, action_noise)})
    dataset.storage.update_episode_metadata([_episode_metadata(r) for r in records])
    return dataset


def record_dataset(
    policy: str,
    suite: str = "random",
    episodes: int = 10,
    *,
    seed: int = 0,
    dataset_id: str | None = None,
    out: str | os.PathLike[str] | None = None,
    env_id: str = DEFAULT_ENV_ID,
    observation: str = "table",
    max_episode_steps: int | None = None,
    env_kwargs: Mapping[str, Any] | None = None,
    description: str | None = None,
    action_noise: float = 0.0,
) -> Any:
    """Record ``policy`` on ``suite`` into a Minari dataset and return it (a ``minari.MinariDataset``).

    Parameters
    ----------
    policy : str
        A ``rantzer bench`` policy spec (``analytic:safe``, ``analytic:paper``, ``random``, ``sb3:PPO:model.zip``).
    suite : {"random", "paper"}
        ``random``: ``episodes`` random scenes of the env, seeds ``seed, seed + 1, ...``; ``paper``: the named
        scenes from their own starts.
    episodes : int
        Episodes of the ``random`` suite.
    seed : int
        First seed of the ``random`` suite (default 0). Its seeds ``seed .. seed + episodes - 1`` must be
        training seeds (below ``rantzer_envs.seeding.EVAL_SEED_BASE = 1_000_000``, ``ValueError`` otherwise):
        the benchmark evaluates on the seeds above, so no recorded episode is an evaluation episode.
    dataset_id : str, optional
        Minari id ``namespace/name-vN``; default :func:`default_dataset_id` ``(suite, policy)``.
    out : path, optional
        Minari datasets root (``MINARI_DATASETS_PATH``, default ``~/.minari/datasets``); the dataset is written
        to ``out/<dataset_id>/`` and read back with ``minari.load_dataset(dataset_id)`` under that root.
    env_id : str
        A registered RantzerNav id (default :data:`DEFAULT_ENV_ID`).
    observation : {"table", "lidar"}
        What the dataset stores; the policy acts on the table observation either way.
    max_episode_steps : int, optional
        Time limit (default: the registered one); it is part of the recorded env spec.
    env_kwargs : mapping, optional
        Further env keyword arguments (recorded in the env spec).
    action_noise : float
        Std (action units, in ``[0, 1]``) of the Gaussian noise added to the actions the env is stepped with;
        the policy's own actions are kept in ``infos["expert_action"]`` (see :mod:`rantzer_envs.datasets.noise`).
        Default 0: the dataset is the policy's own rollouts.
    """
    minari = require_minari()
    _check_inputs(observation, max_episode_steps)
    sigma = check_action_noise(action_noise)
    plan = resolve_bench(policy, suite, episodes, seed)
    dataset_id = default_dataset_id(suite, plan.policy) if dataset_id is None else dataset_id
    with datasets_root(out):
        _check_dataset_id(dataset_id)
        recorded, twin = make_envs(env_id, observation, max_episode_steps, env_kwargs or {})
        noise = None
        if sigma > 0:
            recorded = ExpertActionLabel(recorded)
            noise = ActionNoise(sigma, recorded)
        collector = open_collector(minari, recorded)
        try:
            records = [run_episode(collector, twin, plan, k, noise) for k in range(len(plan.episodes))]
            dataset = save_dataset(collector, plan, dataset_id, env_id, observation, records, description, sigma)
        finally:
            collector.close()
            if twin is not None:
                twin.close()
    return dataset


def _version() -> str:
    from rantzer_envs import __version__

    return __version__


def _description(plan: BenchPlan, env_id: str, observation: str, action_noise: float) -> str:
    noise = f", actions perturbed by N(0, {action_noise:g}^2), labels in infos expert_action" if action_noise else ""
    return (
        f"{plan.policy} on the {plan.suite} suite of {env_id} ({len(plan.episodes)} episodes, {observation} "
        f"observations{noise}), recorded by rantzer_envs"
    )


def _metadata(
    plan: BenchPlan, env_id: str, observation: str, records: list[EpisodeRecord], action_noise: float
) -> dict[str, Any]:
    return {
        "policy": plan.policy,
        "action_noise": action_noise,
        "suite": plan.suite,
        "env_id": env_id,
        "observation": observation,
        "seeds": [r.seed for r in records],
        "options": [e.options for e in plan.episodes],
        "gains": [r.gain for r in records],
        "outcomes": [r.outcome for r in records],
        "steps": [r.steps for r in records],
        "success_rate": sum(r.outcome == "success" for r in records) / len(records),
        "rantzer_envs_version": _version(),
    }


def _episode_metadata(record: EpisodeRecord) -> dict[str, Any]:
    return {"gain": math.nan if record.gain is None else record.gain, "outcome": record.outcome}
