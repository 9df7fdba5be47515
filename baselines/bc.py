"""Behaviour cloning from a Minari dataset into an SB3 PPO policy that ``rantzer bench`` loads as ``sb3:PPO:ZIP``.

The actor's mean action is fitted to the dataset's actions by mean-squared error (as the DAgger warm start of
``rantzer_envs.sb3.imitation`` does, but from a fixed dataset, without querying the expert); a dataset recorded
with action noise is fitted to its ``expert_action`` labels instead. Table datasets (RantzerNav-v0 or -v1) get
the rotation-equivariant ``GoalFramePolicy`` (``rantzer_envs.sb3.goal_frame``, acts on raw observations); other
observations (or ``--network mlp``) an ``MlpPolicy`` that normalises its input by the dataset's statistics inside
the network. The value network is left untrained (continue with PPO if wanted).

    python scripts/make_datasets.py --policy analytic:paper --episodes 400 --out rantzer-out/datasets
    python baselines/bc.py --dataset rantzer/nav-random/analytic-paper-v0 --datasets-root rantzer-out/datasets \
        --out rantzer-out/bc-paper.zip
    rantzer bench --policy sb3:PPO:rantzer-out/bc-paper.zip --suite random --episodes 200

A JSON report (dataset, env and env version, samples, losses, wall time) is written beside the zip; ``rantzer
bench`` reads the env version from it.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

#: Hidden widths of the clone's actor (and critic), tanh. Wider than the shipped PPO's 64 x 64: the
#: ``analytic:safe`` expert's per-scene gain is not in the observation, and 64 x 64 underfits it
#: (baselines/README.md, "Behaviour cloning from the offline datasets").
NET_ARCH = (256, 256)
LOG_STD = -1.5
#: Variance floor of the input normalisation (observations are in metres; 1e-4 is a 1 cm spread).
VAR_FLOOR = 1e-4
#: ``--network`` choices.
NETWORKS = ("auto", "mlp")


def load_pairs(dataset: Any, max_samples: int | None = None) -> tuple[np.ndarray, np.ndarray]:
    """``(observations (N, D), labels (N, 2))`` float32: every step's observation before its action.

    The label is the step's action, or, in a dataset recorded with action noise, the policy's own action
    ``infos["expert_action"][1:]`` (the env was stepped with a perturbed one; see
    ``rantzer_envs.datasets.noise``).
    """
    from rantzer_envs.datasets.noise import EXPERT_ACTION

    obs, act = [], []
    for episode in dataset.iterate_episodes():
        obs.append(np.asarray(episode.observations[:-1], dtype=np.float32))
        infos = episode.infos or {}
        labels = infos[EXPERT_ACTION][1:] if EXPERT_ACTION in infos else episode.actions
        act.append(np.asarray(labels, dtype=np.float32))
    o, a = np.concatenate(obs), np.concatenate(act)
    if max_samples is not None:
        o, a = o[:max_samples], a[:max_samples]
    return o, a


def parse_net_arch(text: str) -> list[int]:
    """``"256,256"`` -> ``[256, 256]``: hidden layer widths of the actor (and critic), each >= 1."""
    try:
        widths = [int(w) for w in str(text).split(",")]
    except ValueError:
        widths = []
    if not widths or any(w < 1 for w in widths):
        raise ValueError(f"--net-arch={text!r}: must be comma-separated integers >= 1, e.g. 64,64")
    return widths


def normalizer_kwargs(obs: np.ndarray) -> dict[str, Any]:
    """``NormalizedFlatten`` statistics of the dataset's observations (clip 10; variance floor ``VAR_FLOOR``).

    A column that never varies in the data (e.g. the ``valid`` flag of a row that is never filled) gets the
    floor as its variance, so an unseen value there is clipped at +-10 rather than blown up by 1 / sqrt(eps).
    """
    mean = obs.mean(axis=0, dtype=np.float64)
    var = np.maximum(obs.var(axis=0, dtype=np.float64), VAR_FLOOR)
    return {"mean": mean.tolist(), "var": var.tolist(), "clip_obs": 10.0, "epsilon": 0.0}


def build_model(
    env: Any,
    mirror: bool,
    seed: int,
    net_arch: list[int] | None = None,
    normalizer: dict[str, Any] | None = None,
    network: str = "auto",
) -> Any:
    """A PPO model for ``env``: ``GoalFramePolicy`` on RantzerNav table observations, else ``MlpPolicy``.

    ``normalizer``: :func:`normalizer_kwargs` of the data; the ``MlpPolicy`` then normalises its raw input with
    them inside the network (``NormalizedFlatten``, stored in the zip), so the saved model acts on raw
    observations. ``GoalFramePolicy`` ignores it (its features are on unit scales already).
    ``network="mlp"``: ``MlpPolicy`` on table observations too.
    """
    import torch as th
    from stable_baselines3 import PPO

    from rantzer_envs.sb3.goal_frame import GoalFramePolicy, table_layout
    from rantzer_envs.sb3.obs_normalizer import NormalizedFlatten

    widths = list(NET_ARCH) if net_arch is None else list(net_arch)
    kwargs: dict[str, Any] = {
        "net_arch": {"pi": widths, "vf": widths},
        "activation_fn": th.nn.Tanh,
        "log_std_init": LOG_STD,
    }
    try:
        if network == "mlp":
            raise ValueError("network='mlp'")
        table_layout(env.observation_space)  # either version's table (v1: with the wall rows)
        policy: Any = GoalFramePolicy
        kwargs["mirror"] = mirror
    except ValueError:
        policy = "MlpPolicy"
        if normalizer is not None:
            kwargs["features_extractor_class"] = NormalizedFlatten
            kwargs["features_extractor_kwargs"] = normalizer
    return PPO(policy, env, policy_kwargs=kwargs, seed=seed, device="cpu", verbose=0)


def fit(
    model: Any,
    obs: np.ndarray,
    act: np.ndarray,
    *,
    epochs: int,
    batch_size: int,
    learning_rate: float,
    seed: int,
    holdout: float = 0.05,
) -> dict[str, Any]:
    """Fit the actor's mean to ``act`` by MSE (Adam, minibatches); returns losses on the fit and held-out rows."""
    import torch as th

    from rantzer_envs.sb3.imitation import _actor_parameters, _mean_actions

    rng = np.random.default_rng(seed)
    order = rng.permutation(obs.shape[0])
    n_hold = round(holdout * obs.shape[0])
    hold, train = order[:n_hold], order[n_hold:]
    x, y = th.as_tensor(obs), th.as_tensor(act)
    optimizer = th.optim.Adam(_actor_parameters(model), lr=learning_rate)
    policy = model.policy

    def mse(rows: np.ndarray) -> float:
        if rows.size == 0:
            return float("nan")
        with th.no_grad():
            idx = th.as_tensor(rows)
            return float(((_mean_actions(model, x[idx]) - y[idx]) ** 2).sum(dim=1).mean())

    history = [{"epoch": 0, "train_mse": mse(train), "holdout_mse": mse(hold)}]
    for epoch in range(1, epochs + 1):
        policy.set_training_mode(True)
        for start in range(0, train.size, batch_size):
            idx = th.as_tensor(train[start : start + batch_size])
            loss = ((_mean_actions(model, x[idx]) - y[idx]) ** 2).sum(dim=1).mean()
            optimizer.zero_grad()
            loss.backward()
            optimizer.step()
        rng.shuffle(train)
        policy.set_training_mode(False)
        history.append({"epoch": epoch, "train_mse": mse(train), "holdout_mse": mse(hold)})
    return {"samples": int(obs.shape[0]), "holdout_samples": int(n_hold), "history": history}


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--dataset", required=True, metavar="ID", help="Minari dataset id")
    p.add_argument("--datasets-root", metavar="DIR", help="Minari datasets root (default MINARI_DATASETS_PATH)")
    p.add_argument("--out", required=True, metavar="ZIP", help="where the SB3 model is saved")
    p.add_argument("--epochs", type=int, default=60)
    p.add_argument("--batch-size", type=int, default=512)
    p.add_argument("--learning-rate", type=float, default=1e-3)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--max-samples", type=int, default=None, help="use only the first N steps")
    p.add_argument("--mirror", action=argparse.BooleanOptionalAction, default=True, help="GoalFramePolicy mirror")
    p.add_argument(
        "--network",
        default="auto",
        help="auto: GoalFramePolicy on table observations, else MlpPolicy; mlp: MlpPolicy always",
    )
    default_arch = ",".join(str(w) for w in NET_ARCH)
    p.add_argument("--net-arch", default=default_arch, metavar="W,W", help=f"hidden widths (default {default_arch})")
    p.add_argument(
        "--normalize",
        action=argparse.BooleanOptionalAction,
        default=True,
        help="MlpPolicy: normalise inputs by the dataset's statistics inside the network (default on)",
    )
    p.add_argument("--threads", type=int, default=1, help="torch threads (default 1)")
    return p


def _check(args: argparse.Namespace) -> None:
    for name, low in (("epochs", 1), ("batch_size", 1), ("threads", 1), ("max_samples", 1)):
        value = getattr(args, name)
        if value is not None and value < low:
            raise ValueError(f"--{name.replace('_', '-')}={value}: must be >= {low}")
    if not np.isfinite(args.learning_rate) or args.learning_rate <= 0:
        raise ValueError(f"--learning-rate={args.learning_rate}: must be a finite number > 0")
    parse_net_arch(args.net_arch)
    if args.network not in NETWORKS:
        raise ValueError(f"--network={args.network!r}: must be one of {', '.join(NETWORKS)}")
    if not str(args.out).endswith(".zip"):
        raise ValueError(f"--out={args.out!r}: must end in .zip (the file rantzer bench loads)")


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        _check(args)
        if args.datasets_root is not None:
            os.environ["MINARI_DATASETS_PATH"] = str(Path(args.datasets_root).resolve())
        import torch as th

        import rantzer_envs  # noqa: F401  (registers the envs)
        from rantzer_envs.datasets import require_minari

        minari = require_minari()
        try:
            dataset = minari.load_dataset(args.dataset)
        except (FileNotFoundError, ValueError) as exc:
            raise ValueError(f"--dataset={args.dataset!r}: cannot load it ({' '.join(str(exc).split())})") from None
    except (ValueError, ImportError) as exc:
        print(f"bc.py: error: {exc}", file=sys.stderr)
        return 2
    th.set_num_threads(args.threads)
    t0 = time.perf_counter()
    env = dataset.recover_environment()
    obs, act = load_pairs(dataset, args.max_samples)
    net_arch = parse_net_arch(args.net_arch)
    normalizer = normalizer_kwargs(obs) if args.normalize else None
    model = build_model(env, args.mirror, args.seed, net_arch, normalizer, args.network)
    report = fit(
        model,
        obs,
        act,
        epochs=args.epochs,
        batch_size=args.batch_size,
        learning_rate=args.learning_rate,
        seed=args.seed,
    )
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    model.save(str(out))
    meta = dataset.storage.metadata
    report.update(
        {
            "dataset": args.dataset,
            "dataset_policy": meta.get("rantzer", {}).get("policy"),
            "dataset_action_noise": meta.get("rantzer", {}).get("action_noise", 0.0),
            "env": env.spec.id if env.spec is not None else None,
            "env_version": getattr(getattr(env.unwrapped, "config", None), "version", None),
            "env_spec": env.spec.to_json() if env.spec is not None else None,
            "epochs": args.epochs,
            "batch_size": args.batch_size,
            "learning_rate": args.learning_rate,
            "seed": args.seed,
            "mirror": args.mirror,
            "network": args.network,
            "net_arch": net_arch,
            "normalize": args.normalize,
            "policy_class": type(model.policy).__name__,
            "wall_time_s": round(time.perf_counter() - t0, 1),
        }
    )
    out.with_suffix(".json").write_text(json.dumps(report, indent=1) + "\n", encoding="utf-8")
    last = report["history"][-1]
    print(
        f"{out}: {report['samples']} samples, {args.epochs} epochs, train MSE {last['train_mse']:.4g}, "
        f"held-out MSE {last['holdout_mse']:.4g}, {report['wall_time_s']} s"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
