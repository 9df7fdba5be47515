"""Train a Stable-Baselines3 agent on RantzerNav (default RantzerNav-v1) or a formation; save model + metadata.

Usage::

    python baselines/train.py --algo ppo --seed 0 --out baselines/models   # RantzerNav-v1
    python baselines/train.py --env RantzerNav-v0 --algo ppo --seed 0 --out baselines/models
    python baselines/train.py --env formation:square --algo ppo --seed 0 --out baselines/models      # formation_v1
    python baselines/train.py --env formation_v0:square --algo ppo --seed 0 --out baselines/models   # frozen v0

Writes ``OUT/<algo>-<env>.zip``, ``OUT/<algo>-<env>.vecnormalize.pkl`` (if the hyperparameters normalise) and
``OUT/<algo>-<env>.json`` (command, env id and ``env_version``, seed, steps, wall time, package versions,
evaluation results; ``rantzer bench`` runs the zip on the ``env_version`` recorded there). Observation
normalisation is baked into the zip (:mod:`rantzer_envs.sb3.obs_normalizer`): the zip alone acts on raw
observations; the ``.pkl`` is kept for continuing training (reward statistics). Training reset seeds stay
below ``rantzer_envs.seeding.EVAL_SEED_BASE`` (1_000_000). The final evaluation is a named ``rantzer bench`` suite
(``--eval-suite``, default ``random``) run through the bench's library API on the saved zip, exactly as
``rantzer bench --suite SUITE --episodes N --seed 0 --policy sb3:ALGO:ZIP`` runs it (episode ``i`` reset with
``evaluation_seed(0, i) = 1_000_000 + i``; the bench's own scenes and step budget, not the training env_kwargs);
its outcomes are ``success``, ``collision``, ``stalled`` and ``timeout``.

``formation:PRESET`` (or ``formation_v1:PRESET``; recorded as ``formation_v1:PRESET``) trains on the batched
formation_v1 (one engine for all copies, :class:`~rantzer_envs.sb3.BatchedFormationVecEnv`);
``formation_v0:PRESET`` trains the frozen v0 (recorded as ``formation:PRESET``, the id of v0's hyperparameter
blocks and older JSONs). formation_v1's final and periodic evaluations are
:func:`~rantzer_envs.sb3.formation_v1_eval.evaluate_formation_v1` (the ``random`` suite: the env's own episodes of
the evaluation seeds, with the training env_kwargs).

A ``formation_v1`` run whose ``env_kwargs`` hold a ``mix`` (one batched engine per group: several team sizes and
tasks behind one VecEnv, :class:`~rantzer_envs.sb3.mixed_vec_env.MixedFormationVecEnv`) records ``"env":
"formation_v1"``, the spec in ``"env_spec"`` and the observation arguments in ``"obs_kwargs"`` (what the bench adds
to a suite's episode arguments); its final evaluation is :func:`evaluate_mix_block` (each group's own episodes).
A team-policy run (docs/training.md, "Team policies on formation_v1"; none is shipped yet)::

    python baselines/train.py --env formation_v1:random --algo ppo --seed 0 --out rantzer-out/train \
        --hyperparams baselines/hyperparams/experimental/team-equivariant.yml --eval-freq 0 --threads 2

Re-evaluate shipped checkpoints with today's evaluation code (rewrites the ``evaluation`` block of each JSON,
same suite and episode count unless given)::

    python baselines/train.py --evaluate-only baselines/models/*.zip
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import platform
import sys
import time
from importlib import metadata
from pathlib import Path
from typing import Any, NoReturn

HERE = Path(__file__).resolve().parent
ALGOS = ("ppo", "ppo_lstm", "sac", "td3")
#: The bench suite of the final evaluation without ``--eval-suite``.
DEFAULT_EVAL_SUITE = "random"
#: The env trained on without ``--env``.
DEFAULT_ENV = "RantzerNav-v1"
#: The env kwargs of the robot's kinematics, passed to the final evaluation's bench run as its env arguments.
ROBOT_KEYS = ("kinematics", "omega_max", "forward_only", "accel_max", "alpha_max", "wheel_base")


def algo_class(algo: str) -> Any:
    """The SB3 algorithm class of ``--algo``."""
    from rantzer_envs.sb3.hyperparams import algo_class as resolve

    return resolve(algo)


def build_parser() -> argparse.ArgumentParser:
    """The command-line interface."""
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument(
        "--env",
        default=DEFAULT_ENV,
        help=f"Gymnasium id (default {DEFAULT_ENV}; RantzerNav-v0 for the first version), formation:PRESET "
        "(formation_v1, also formation_v1:PRESET) or formation_v0:PRESET (the frozen v0)",
    )
    p.add_argument("--algo", choices=ALGOS, default=None, help="required unless --evaluate-only")
    p.add_argument("--timesteps", type=int, default=None, help="env steps (default: n_timesteps of the file)")
    p.add_argument("--seed", type=int, default=0, help="training seed, 0 <= seed < 1_000_000 - n_envs")
    p.add_argument("--n-envs", type=int, default=None, help="envs / formation copies (default: file)")
    p.add_argument("--hyperparams", type=Path, default=None, help="YAML (default hyperparams/<algo>.yml)")
    p.add_argument("--out", type=Path, default=Path("rantzer-out/train"), help="output directory")
    p.add_argument("--name", default=None, help="file stem (default <algo>-<env>)")
    p.add_argument("--eval-episodes", type=int, default=None,
                   help="episodes of the final evaluation (default 20; --evaluate-only: the JSON's)")  # fmt: skip
    p.add_argument("--eval-suite", default=None,
                   help=f"rantzer bench suite of the final evaluation (default {DEFAULT_EVAL_SUITE}; "
                        "--evaluate-only: the JSON's)")  # fmt: skip
    p.add_argument("--evaluate-only", type=Path, nargs="+", default=None, metavar="ZIP",
                   help="train nothing: rewrite the evaluation block of each checkpoint's JSON")  # fmt: skip
    p.add_argument("--eval-freq", type=int, default=50_000, help="periodic evaluation (0: never)")
    p.add_argument("--eval-cb-episodes", type=int, default=10, help="episodes of each periodic evaluation")
    p.add_argument("--progress", action=argparse.BooleanOptionalAction, default=True, help="progress bar")
    p.add_argument("--threads", type=int, default=1, help="torch threads")
    p.add_argument(
        "--time-limit",
        type=float,
        default=None,
        help="stop training after this many seconds of wall time (checked at each env step; default: none)",
    )
    p.add_argument(
        "--init-from",
        type=Path,
        default=None,
        help="start from the weights of this checkpoint (same algo and policy; a curriculum stage), not from scratch",
    )
    p.add_argument(
        "--checkpoint-freq",
        type=int,
        default=0,
        help="also save the model every this many env steps to OUT/checkpoints/ (0: never)",
    )
    p.add_argument("--verbose", type=int, default=0)
    return p


def package_versions() -> dict[str, str]:
    """Versions of the packages that determine a run."""
    out = {"python": platform.python_version()}
    for name in ("rantzer-envs", "stable-baselines3", "torch", "gymnasium", "pettingzoo", "numpy", "pymunk"):
        try:
            out[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            out[name] = "not installed"
    return out


def env_version(env_id: str) -> int | None:
    """The ``RantzerNav`` version of a registered navigation id (``NavConfig.version``); None otherwise."""
    from rantzer_envs.registration import NAV_IDS

    version = NAV_IDS.get(env_id, {}).get("version")
    return version if isinstance(version, int) else None


def _load_now() -> tuple[float, float, float]:
    """The 1, 5 and 15 minute load averages of the machine (zeros where the OS gives none)."""
    import os

    try:
        return os.getloadavg()
    except OSError:
        return (0.0, 0.0, 0.0)


def load_average(start: tuple[float, float, float], *end: float) -> dict[str, Any]:
    """The machine's load average at the start and the end of training (other processes share the cores)."""
    import os

    return {"cpus": os.cpu_count(), "start_1_5_15min": [round(x, 2) for x in start],
            "end_1_5_15min": [round(x, 2) for x in end]}  # fmt: skip


def fail(message: str) -> NoReturn:
    """Exit 2 with one line on stderr (a bad argument)."""
    print(f"train.py: {message}", file=sys.stderr)
    raise SystemExit(2)


def load_initial_weights(model: Any, path: Path) -> dict[str, Any]:
    """Load the policy weights of checkpoint ``path`` into ``model`` (``--init-from``); returns what the metadata
    records of it: the file, and the steps and wall time of its own training (from its ``.json``, if present)."""
    if not path.is_file():
        fail(f"--init-from={path}: no such checkpoint file")
    try:
        model.set_parameters(str(path), exact_match=True, device="cpu")
    except (RuntimeError, ValueError, KeyError) as err:
        first = str(err).strip().splitlines()[0] if str(err).strip() else type(err).__name__
        fail(f"--init-from={path}: its weights do not fit this algo and policy ({first})")
    out: dict[str, Any] = {"file": repo_relative(path)}
    meta_path = path.with_suffix(".json")
    if meta_path.is_file():
        meta = json.loads(meta_path.read_text(encoding="utf-8"))
        for key in ("command", "timesteps", "train_wall_time_s", "total_train_wall_time_s", "init_from"):
            out[key] = meta.get(key)
    return out


def total_wall_time(own: float, init_from: dict[str, Any] | None) -> float | None:
    """Training wall time of this run plus that of every earlier stage it started from (None: unknown)."""
    if init_from is None:
        return own
    parent = init_from.get("total_train_wall_time_s")
    if parent is None:  # a stage trained before totals were recorded: add up its own chain
        stage = init_from.get("train_wall_time_s")
        parent = None if stage is None else total_wall_time(float(stage), init_from.get("init_from"))
    return None if parent is None else own + float(parent)


def repo_relative(path: Path) -> str:
    """``path`` as a JSON records it: relative to the repository when inside it, else as given."""
    try:
        return path.resolve().relative_to(HERE.parent).as_posix()
    except ValueError:
        return str(path)


def evaluate_on_suite(
    model_path: Path, algo: str, env_id: str, suite: str, episodes: int, env_kwargs: dict[str, Any] | None = None
) -> dict[str, Any]:
    """The ``evaluation`` block of a checkpoint: ``rantzer bench`` suite ``suite`` on the zip, by the library API.

    The bench reads the env version from the JSON beside the zip and plays its own episodes of the suite
    (evaluation seed 0: episode ``i`` reset with ``1_000_000 + i``) with its own step budget. A
    ``formation_v1:PRESET`` checkpoint: :func:`evaluate_formation_v1_block` (``env_kwargs``: the training env's).
    """
    import numpy as np

    from rantzer_envs.bench import BenchConfig, run
    from rantzer_envs.sb3.hyperparams import ALGO_CLASSES
    from rantzer_envs.sb3.make import formation_preset, formation_v1_preset

    if formation_v1_preset(env_id) is not None and "mix" in (env_kwargs or {}):
        return evaluate_mix_block(model_path, algo, env_id, episodes, dict(env_kwargs or {}))
    if formation_v1_preset(env_id) is not None:
        return evaluate_formation_v1_block(model_path, algo, env_id, suite, episodes, env_kwargs or {})

    preset = formation_preset(env_id)
    where: dict[str, Any] = {"env": "nav"} if preset is None else {"env": "formation", "formation": preset}
    spec = f"sb3:{ALGO_CLASSES[algo]}:{model_path}"
    # a robot that cannot move sideways is part of the env of the run (rantzer bench --env-arg kinematics=...)
    robot = {k: v for k, v in (env_kwargs or {}).items() if k in ROBOT_KEYS and preset is None}
    t0 = time.perf_counter()
    try:
        config = BenchConfig(
            **where, suites=[suite], episodes=episodes, policies=[spec], seed=0, workers=1, env_args=robot
        )
        results = run(dataclasses.replace(config, plots=False))
    except ValueError as exc:  # an unknown suite, a bad episode count: bad input
        fail(f"--eval-suite={suite}: {str(exc).splitlines()[0]}")
    rows = [r for r in results.episodes if r.policy == spec and r.suite == suite]
    outcomes = [r.outcome for r in rows]
    n = len(rows)
    shown = f"sb3:{ALGO_CLASSES[algo]}:{repo_relative(model_path)}"
    formation = "" if preset is None else f" --env formation --formation {preset}"
    formation += "".join(f" --env-arg {k}={v}" for k, v in robot.items())
    return {
        "suite": suite,
        "command": f"rantzer bench{formation} --suite {suite} --episodes {episodes} --seed 0 --policy {shown}",
        "episodes": n,
        **{f"{o}_rate": outcomes.count(o) / n for o in ("success", "collision", "stalled", "timeout")},
        "mean_return": float(np.mean([r.episode_return for r in rows])),
        "mean_length": float(np.mean([r.steps for r in rows])),
        "seeds": [int(rows[0].seed), int(rows[-1].seed)],
        "wall_time_s": round(time.perf_counter() - t0, 1),
        "outcomes": outcomes,
    }


def evaluate_formation_v1_block(
    model_path: Path, algo: str, env_id: str, suite: str, episodes: int, env_kwargs: dict[str, Any]
) -> dict[str, Any]:
    """The ``evaluation`` block of a ``formation_v1:PRESET`` checkpoint: the zip on the env's own episodes of the
    evaluation seeds ``1_000_000 + i`` (suite ``random``, the only one), by
    :func:`~rantzer_envs.sb3.formation_v1_eval.evaluate_formation_v1`."""
    from rantzer_envs.sb3.evaluation import evaluate_episodes
    from rantzer_envs.seeding import evaluation_seeds

    if suite != DEFAULT_EVAL_SUITE:
        fail(f"--eval-suite={suite}: {env_id} is evaluated on its own seeded episodes only (suite 'random')")
    model = algo_class(algo).load(str(model_path), device="cpu")
    t0 = time.perf_counter()
    result = evaluate_episodes(model, env_id, evaluation_seeds(0, episodes), env_kwargs=env_kwargs)
    block = result.as_dict()
    del block["wall_time_s"]
    return {
        "suite": suite,
        "command": f"rantzer_envs.sb3.evaluate_episodes(model, {env_id!r}, evaluation_seeds(0, {episodes}))",
        **block,
        "wall_time_s": round(time.perf_counter() - t0, 1),
    }


def evaluate_mix_block(
    model_path: Path, algo: str, env_id: str, episodes: int, env_kwargs: dict[str, Any]
) -> dict[str, Any]:
    """The ``evaluation`` block of a mixed ``formation_v1`` run: per group of the mix, the zip on that group's own
    episodes of the evaluation seeds ``1_000_000 + i``
    (:func:`~rantzer_envs.sb3.formation_v1_eval.evaluate_formation_v1` with the common ``env_kwargs`` and the
    group's)."""
    from rantzer_envs.sb3.formation_v1_eval import evaluate_formation_v1
    from rantzer_envs.sb3.make import formation_v1_preset
    from rantzer_envs.sb3.mixed_vec_env import VEC_ENV_KEYS, parse_mix
    from rantzer_envs.seeding import evaluation_seeds

    preset = formation_v1_preset(env_id)
    assert preset is not None
    model = algo_class(algo).load(str(model_path), device="cpu")
    common = {k: v for k, v in env_kwargs.items() if k != "mix" and k not in VEC_ENV_KEYS}
    t0 = time.perf_counter()
    groups = []
    for _, kwargs in parse_mix(env_kwargs["mix"], common):
        formation = kwargs.pop("formation", preset)
        result = evaluate_formation_v1(model, formation, evaluation_seeds(0, episodes), env_kwargs=kwargs)
        block = result.as_dict()
        del block["wall_time_s"], block["outcomes"]
        shown = {k: v for k, v in kwargs.items() if common.get(k, object()) != v or k in ("num_robots", "task")}
        groups.append({"env_kwargs": shown, **block})
    return {
        "suite": "mix",
        "command": f"rantzer_envs.sb3.evaluate_formation_v1(model, {preset!r}, evaluation_seeds(0, {episodes}), "
        "env_kwargs=common | group) per group of the mix",
        "episodes_per_group": episodes,
        "groups": groups,
        "wall_time_s": round(time.perf_counter() - t0, 1),
    }


#: ``formation_v1`` arguments that fix the observation (recorded as ``obs_kwargs`` for the bench).
OBS_KEYS = ("max_degree", "max_sensed", "max_obstacles", "goal_flag", "observation", "num_rays", "lidar_range")


def evaluate_only(zips: list[Path], suite: str | None, episodes: int | None) -> int:
    """``--evaluate-only``: rewrite the ``evaluation`` block of each zip's JSON with :func:`evaluate_on_suite`.

    The suite and episode count are the block's own (a block older than named suites: ``random``) unless given.
    """
    for path in zips:
        meta_path = path.with_suffix(".json")
        if not path.is_file() or not meta_path.is_file():
            fail(f"--evaluate-only={path}: needs the zip and its .json beside it")
        meta = json.loads(meta_path.read_text(encoding="utf-8"))
        old = meta.get("evaluation") or {}
        named = old.get("suite") if "command" in old else None  # blocks before named suites carry a description
        block = evaluate_on_suite(
            path,
            str(meta["algo"]),
            str(meta.get("env_spec", meta["env"])),
            suite or named or DEFAULT_EVAL_SUITE,
            episodes or int(old.get("episodes", 20)),
            dict((meta.get("hyperparams") or {}).get("env_kwargs") or {}),
        )
        meta["evaluation"] = block
        meta_path.write_text(json.dumps(meta, indent=2) + "\n", encoding="utf-8")
        print(
            f"{path.name}: {block['suite']} suite, {block['episodes']} episodes: success {block['success_rate']:.1%}, "
            f"collision {block['collision_rate']:.1%}, stalled {block['stalled_rate']:.1%} -> {meta_path.name}"
        )
    return 0


def main(argv: list[str] | None = None) -> int:
    """Train, save and evaluate; returns the process exit code."""
    args = build_parser().parse_args(argv)
    from rantzer_envs.sb3.make import training_env_id

    args.env = training_env_id(args.env)  # formation:PRESET is formation_v1, formation_v0:PRESET the frozen v0
    if args.evaluate_only is not None:
        return evaluate_only(args.evaluate_only, args.eval_suite, args.eval_episodes)
    if args.algo is None:
        fail("--algo: required (one of " + ", ".join(ALGOS) + ") unless --evaluate-only")
    eval_episodes = 20 if args.eval_episodes is None else args.eval_episodes
    eval_suite = args.eval_suite or DEFAULT_EVAL_SUITE
    import numpy as np
    import torch
    from stable_baselines3.common.noise import NormalActionNoise
    from stable_baselines3.common.vec_env import VecNormalize

    from rantzer_envs.sb3.eval_callback import BenchEvalCallback
    from rantzer_envs.sb3.evaluation import evaluate_episodes
    from rantzer_envs.sb3.hyperparams import (
        load_hyperparams,
        resolve_learning_rate,
        resolve_policy,
        torch_policy_kwargs,
    )
    from rantzer_envs.sb3.make import env_file_stem, make_vec_env, wrap_normalize
    from rantzer_envs.sb3.obs_normalizer import bake_obs_normalization
    from rantzer_envs.seeding import EVAL_SEED_BASE, evaluation_seeds

    torch.set_num_threads(max(1, args.threads))
    hp_file = args.hyperparams or HERE / "hyperparams" / f"{args.algo}.yml"
    try:
        hp = load_hyperparams(hp_file, args.env, args.algo)
    except (OSError, ValueError) as exc:  # a missing or invalid file, an unknown env block: bad input
        fail(f"--hyperparams={hp_file}: {str(exc).splitlines()[0] if str(exc) else type(exc).__name__}")
    n_envs = args.n_envs if args.n_envs is not None else hp.n_envs
    timesteps = args.timesteps if args.timesteps is not None else hp.n_timesteps
    for name, value in (
        ("--timesteps", timesteps),
        ("--n-envs", n_envs),
        ("--eval-episodes", eval_episodes),
    ):
        if value < 1:
            fail(f"{name}={value}: must be >= 1")
    if args.time_limit is not None and not (args.time_limit > 0 and math.isfinite(args.time_limit)):
        fail(f"--time-limit={args.time_limit}: must be a finite number of seconds > 0")
    if args.init_from is not None and not args.init_from.is_file():
        fail(f"--init-from={args.init_from}: no such checkpoint file")
    stem = args.name or f"{args.algo}-{env_file_stem(args.env)}"
    args.out.mkdir(parents=True, exist_ok=True)

    train_env = wrap_normalize(
        make_vec_env(args.env, n_envs, args.seed, env_kwargs=hp.env_kwargs, vec_env=hp.vec_env),
        hp.normalize,
        training=True,
    )
    algo_kwargs: dict[str, Any] = dict(hp.algo_kwargs)
    if "learning_rate" in algo_kwargs:
        algo_kwargs["learning_rate"] = resolve_learning_rate(algo_kwargs["learning_rate"])
    noise_std = algo_kwargs.pop("action_noise_std", None)
    if noise_std is not None:
        dim = int(train_env.action_space.shape[0])  # type: ignore[index]
        sigma = float(noise_std) * np.ones(dim)
        algo_kwargs["action_noise"] = NormalActionNoise(mean=np.zeros(dim), sigma=sigma)
    algo_cls = algo_class(args.algo)
    model = algo_cls(
        resolve_policy(hp.policy),
        train_env,
        seed=args.seed,
        device="cpu",
        verbose=args.verbose,
        policy_kwargs=torch_policy_kwargs(hp.policy_kwargs),
        **algo_kwargs,
    )
    init_from = None
    if args.init_from is not None:
        init_from = load_initial_weights(model, args.init_from)
    callback: Any = None
    evaluator = None
    if args.eval_freq > 0:
        # periodic evaluation by the bench's runner, on seeds still below the evaluation seeds
        eval_seeds = [EVAL_SEED_BASE // 2 + args.seed + k for k in range(args.eval_cb_episodes)]
        callback = evaluator = BenchEvalCallback(
            args.env,
            eval_seeds,
            max(1, args.eval_freq // train_env.num_envs),
            env_kwargs=hp.env_kwargs,
            normalize_obs=lambda: train_env.normalize_obs if isinstance(train_env, VecNormalize) else None,
            verbose=args.verbose,
        )
    t0 = time.perf_counter()
    t0_load = _load_now()
    if args.time_limit is not None:
        from stable_baselines3.common.callbacks import CallbackList

        from rantzer_envs.sb3.eval_callback import WallTimeLimit

        limit = WallTimeLimit(t0, args.time_limit)
        callback = limit if callback is None else CallbackList([callback, limit])
    if args.checkpoint_freq > 0:
        from stable_baselines3.common.callbacks import CallbackList, CheckpointCallback

        every = max(1, args.checkpoint_freq // train_env.num_envs)
        saver = CheckpointCallback(every, str(args.out / "checkpoints"), name_prefix=stem)
        callback = saver if callback is None else CallbackList([callback, saver])
    if hp.log_std_floor is not None:
        from stable_baselines3.common.callbacks import CallbackList

        from rantzer_envs.sb3.log_std_floor import LogStdFloor

        floor = LogStdFloor(hp.log_std_floor)
        callback = floor if callback is None else CallbackList([callback, floor])
    pretrain_report = None
    after_pretrain = None
    ppo_steps = timesteps
    if hp.pretrain is not None:
        from rantzer_envs.sb3.imitation import PretrainConfig, dagger, set_actor_trainable

        cfg = PretrainConfig.coerce(hp.pretrain)
        # the DAgger env's seeds: above the PPO envs', below the periodic evaluation's (500_000 + seed)
        pretrain_report = dagger(model, args.env, n_envs, 100_000 + args.seed, cfg, env_kwargs=hp.env_kwargs)
        after_pretrain = evaluate_episodes(
            model, args.env, evaluation_seeds(0, eval_episodes), env_kwargs=hp.env_kwargs
        )
        print(
            f"DAgger warm start: {pretrain_report['env_steps']} env steps in {pretrain_report['wall_time_s']} s; "
            f"success {after_pretrain.success_rate:.1%}, collision {after_pretrain.collision_rate:.1%}"
        )
        if cfg.critic_steps:
            set_actor_trainable(model, False)  # fit the value function to the warm-started actor first
            model.learn(total_timesteps=min(cfg.critic_steps, timesteps), progress_bar=args.progress)
            set_actor_trainable(model, True)
            ppo_steps = max(0, timesteps - int(model.num_timesteps))
    if ppo_steps:
        model.learn(
            total_timesteps=ppo_steps,
            callback=callback,
            progress_bar=args.progress,
            reset_num_timesteps=model.num_timesteps == 0,
        )
    train_wall = time.perf_counter() - t0

    total = total_wall_time(train_wall, init_from)
    model_path = args.out / f"{stem}.zip"
    files = {"model": model_path.name}
    baked = False
    if isinstance(train_env, VecNormalize):
        stats = args.out / f"{stem}.vecnormalize.pkl"
        train_env.save(str(stats))
        files["vecnormalize"] = stats.name
        if train_env.norm_obs:
            bake_obs_normalization(model, train_env)
            baked = True
    model.save(model_path)
    periodic = evaluator.history if evaluator is not None else []
    mixed = args.env.startswith("formation_v1:") and "mix" in hp.env_kwargs
    meta = {
        "command": [
            Path(sys.executable).name,
            "baselines/train.py",
            *(argv if argv is not None else sys.argv[1:]),
        ],
        "env": "formation_v1" if mixed else args.env,
        **({"env_spec": args.env} if mixed else {}),
        **(
            {"obs_kwargs": {k: hp.env_kwargs[k] for k in OBS_KEYS if k in hp.env_kwargs}}
            if args.env.startswith("formation_v1:")
            else {}
        ),
        "env_version": hp.env_kwargs.get("version", env_version(args.env)),
        "algo": args.algo,
        "seed": args.seed,
        "n_envs": n_envs,
        "timesteps": int(model.num_timesteps),
        "train_wall_time_s": round(train_wall, 1),
        "total_train_wall_time_s": None if total is None else round(total, 1),
        "time_limit_s": args.time_limit,
        "load_average": load_average(t0_load, *_load_now()),
        "stopped_by_time_limit": bool(args.time_limit is not None and int(model.num_timesteps) < timesteps),
        "torch_threads": torch.get_num_threads(),
        "hyperparams_file": repo_relative(hp_file),
        "hyperparams": {
            "n_envs": hp.n_envs,
            "policy": hp.policy,
            "normalize": hp.normalize,
            "vec_env": hp.vec_env,
            "env_kwargs": hp.env_kwargs,
            "policy_kwargs": hp.policy_kwargs,
            "pretrain": hp.pretrain,
            "log_std_floor": hp.log_std_floor,
            **hp.algo_kwargs,
        },
        "files": files,
        "obs_normalization_baked_into_zip": baked,
        "versions": package_versions(),
        "evaluation": None,  # below, once the JSON (read by the bench for the env version) is written
        "pretrain": pretrain_report,
        "init_from": init_from,
        "evaluation_after_pretrain": None if after_pretrain is None else after_pretrain.as_dict(),
        "periodic_evaluation": periodic,
    }
    meta_path = args.out / f"{stem}.json"
    meta_path.write_text(json.dumps(meta, indent=2) + "\n", encoding="utf-8")
    # Evaluate what was written: the zip alone, on raw observations (normalisation baked in), on a bench suite.
    final = meta["evaluation"] = evaluate_on_suite(
        model_path, args.algo, args.env, eval_suite, eval_episodes, dict(hp.env_kwargs)
    )
    meta_path.write_text(json.dumps(meta, indent=2) + "\n", encoding="utf-8")
    blocks = final["groups"] if "groups" in final else [final]
    for block in blocks:
        where = f" {block['env_kwargs']}" if "env_kwargs" in block else ""
        print(
            f"{stem}: {model.num_timesteps} steps in {train_wall:.0f} s; {final['suite']} suite{where}: success "
            f"{block['success_rate']:.1%}, collision {block['collision_rate']:.1%} over {block['episodes']} episodes "
            f"-> {model_path}"
        )
    train_env.close()
    return 0


if __name__ == "__main__":
    sys.exit(main())
