"""The one bridge from dataset recording to the benchmark's policy specs and suites (``rantzer_envs.bench``).

Recording needs three things the benchmark already defines: which episodes a suite holds (their seeds and
reset options), the actor of a policy spec on one episode, and the analytic gain it uses there.
:func:`resolve_bench` returns them; nothing else in :mod:`rantzer_envs.datasets` imports ``rantzer_envs.bench``.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from rantzer_envs.scenes.model import NavScene

#: Suites a dataset can be recorded on.
DATASET_SUITES = ("paper", "random")

#: ``act(obs (D,)) -> action (2,)`` for one episode.
EpisodeActor = Callable[[np.ndarray], np.ndarray]


@dataclass(frozen=True)
class PlannedEpisode:
    """One episode to record: ``env.reset(seed=seed, options=options)``."""

    index: int
    seed: int
    options: dict[str, Any] | None


@dataclass(frozen=True)
class BenchPlan:
    """A policy spec and a suite, resolved by the benchmark's own code.

    Attributes
    ----------
    policy : str
        The spec as the benchmark normalises it (the dataset's label).
    policy_kind : str
        ``analytic``, ``sb3``, ``random``, ``zero`` or ``module``.
    suite : str
    episodes : tuple of PlannedEpisode
    actor : callable
        ``actor(episode, env) -> (act, gain)`` after ``env.reset``: ``act`` maps one observation of that env to
        its action, ``gain`` is the analytic ``k_a`` of the episode's scene (None for other policies).
    """

    policy: str
    policy_kind: str
    suite: str
    episodes: tuple[PlannedEpisode, ...]
    actor: Callable[[PlannedEpisode, Any], tuple[EpisodeActor, float | None]]


def resolve_bench(policy: str, suite: str, episodes: int, seed: int) -> BenchPlan:
    """Resolve ``policy`` and ``suite`` with ``rantzer_envs.bench`` (``ValueError`` naming a bad input).

    ``random``: ``episodes`` episodes of the env's own random scenes, seeds ``seed .. seed + episodes - 1``,
    all of the *training stream* (below ``rantzer_envs.seeding.EVAL_SEED_BASE``; ``ValueError`` naming
    ``seed`` otherwise), so a dataset never holds an episode of the benchmark's random suite, which resets
    with evaluation seeds. ``paper``: the benchmark's named scenes from their own starts (``episodes`` is
    ignored), passed to the env by preset name in ``reset(options={"scene": name})``, on the benchmark's own
    evaluation seeds: a paper dataset *is* the benchmark's paper suite (fit on it, and you evaluate there on
    the training scenes).
    """
    from rantzer_envs.bench import Episode, check_policy, make_actor, nav_gain, paper_suite, parse_policy
    from rantzer_envs.seeding import check_training_seed

    spec = parse_policy(policy, "nav")
    check_policy(spec)
    if isinstance(episodes, bool) or not isinstance(episodes, int) or episodes < 1:
        raise ValueError(f"episodes={episodes!r}: must be an integer >= 1")
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise ValueError(f"seed={seed!r}: must be an integer >= 0")
    if suite == "random":
        check_training_seed(seed, episodes, "seed")
        planned = tuple(PlannedEpisode(k, seed + k, None) for k in range(episodes))
    elif suite == "paper":
        planned = tuple(PlannedEpisode(e.episode, e.seed, {"scene": e.scene_name}) for e in paper_suite(seed))
    else:
        raise ValueError(f"suite={suite!r}: must be one of {', '.join(DATASET_SUITES)}")

    def actor(planned_episode: PlannedEpisode, env: Any) -> tuple[EpisodeActor, float | None]:
        base = env.unwrapped
        scene = base.scene
        if not isinstance(scene, NavScene):
            raise ValueError("env: reset the env before asking for its actor")
        q = base.position
        episode = Episode(
            suite, planned_episode.index, planned_episode.seed, scene.with_start((float(q[0]), float(q[1])))
        )
        if spec.kind == "analytic" and spec.gain == "safe":  # the auditor once, not once per call below
            from rantzer_envs.audit import safe_gain

            episode = dataclasses.replace(episode, safe_gain=float(safe_gain(scene.with_start(None))))
        batch_actor = make_actor(spec, [episode], env=env, batched=False)
        gain = float(nav_gain(spec, episode)) if spec.kind == "analytic" else None

        def act(obs: np.ndarray) -> np.ndarray:
            return np.asarray(batch_actor(np.asarray(obs)[None]), dtype=np.float64).reshape(-1)

        return act, gain

    return BenchPlan(spec.text, spec.kind, suite, planned, actor)
