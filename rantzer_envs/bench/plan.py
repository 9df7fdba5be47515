"""From a :class:`~rantzer_envs.bench.config.BenchConfig` to a :class:`Plan`: the policies parsed and checked,
the suites' episodes drawn, the jobs cut; and the ``config`` and ``suites`` blocks of ``results.json``."""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from rantzer_envs.bench.config import BenchConfig
from rantzer_envs.bench.rollout import (
    DEFAULT_CHUNK,
    DEFAULT_MAX_STEPS,
    SINGLE_CHUNK,
    Job,
    RunSettings,
    make_sim,
    split_jobs,
)
from rantzer_envs.bench.safe_gains import paper_bound
from rantzer_envs.bench.specs import (
    PolicySpec,
    check_policy,
    check_policy_kinematics,
    check_sb3_fits,
    check_spaces,
    load_sb3,
    make_env,
    parse_policy,
    robot_kinematics,
)
from rantzer_envs.bench.suites import FILES_DEF, FILES_SUITE, SUITES, Episode, SuiteContext, SuiteDef, file_suite
from rantzer_envs.scenes.model import NavScene

#: Where the shipped checkpoints are (in the working directory or the source checkout).
MODELS = Path("baselines") / "models"
#: The shipped formation_v1 team policy (one policy shared by the agents, any N).
TEAM = "ppo-formation-v1.zip"


@dataclass(frozen=True)
class Plan:
    """A validated run, what :func:`rantzer_envs.bench.run` executes: the config, the checked policies, the
    suites' episodes, the version of each ``sb3:`` policy (by spec text; the others run on
    ``config.default_env_version``) and the notes for the user."""

    config: BenchConfig
    policies: tuple[PolicySpec, ...]
    suites: dict[str, tuple[Episode, ...]]
    versions: dict[str, int] = field(default_factory=dict)
    notes: tuple[str, ...] = ()

    @property
    def settings(self) -> RunSettings:
        """How the config's episodes are stepped (the run's step budget, stall detector and env arguments)."""
        c = self.config
        return RunSettings(
            max_steps=c.max_steps or DEFAULT_MAX_STEPS,
            stall_speed=c.stall_speed,
            stall_window=c.stall_window,
            env_args=c.env_arg_items,
        )

    def env_version(self, policy: PolicySpec) -> int:
        """The ``RantzerNav`` version ``policy`` runs on (navigation runs)."""
        return self.versions.get(policy.text, self.config.default_env_version)

    def suite(self, name: str) -> SuiteDef:
        """The definition of suite ``name`` of the run (``files``: the suite of scene files)."""
        return SUITES.get((self.config.env, name), FILES_DEF)

    def suite_settings(self, suite: str) -> RunSettings:
        """:attr:`settings` with the suite's own step budget (``forest``) unless ``max_steps`` was given."""
        own = self.suite(suite).max_steps
        if own is None or self.config.max_steps is not None:
            return self.settings
        return dataclasses.replace(self.settings, max_steps=own)

    def runs(self, policy: PolicySpec, suite: str) -> bool:
        """Whether ``policy`` runs ``suite``: only the suites its env version takes."""
        return self.env_version(policy) in self.suite(suite).env_versions

    def jobs(self, policies: tuple[PolicySpec, ...], *, record: bool) -> list[Job]:
        """Every policy on every suite it runs, cut into jobs of ``chunk`` episodes."""
        out: list[Job] = []
        for policy in policies:
            for name, episodes in self.suites.items():
                if not self.runs(policy, name):
                    continue
                chunk = self.config.chunk or (DEFAULT_CHUNK if policy.batched else SINGLE_CHUNK)
                keep = 0 if not record else (self.config.plot_episodes if self.suite(name).sampled else len(episodes))
                version = self.env_version(policy)
                settings = self.suite_settings(name)
                out += split_jobs(policy, episodes, settings, chunk=chunk, record=keep, env_version=version)
        return out

    def config_block(self) -> dict[str, Any]:
        """The ``config`` entry of ``results.json``."""
        c, s = self.config, self.settings
        return {
            "env": c.env,
            "env_version": c.default_env_version,
            "policy_env_versions": {p.text: self.env_version(p) for p in self.policies},
            "formation": c.formation,
            "episodes": c.episodes,
            "seed": c.seed,
            "suites": list(self.suites),
            "scene_files": list(c.scene_files),
            "max_steps": s.max_steps,
            "stall_speed": s.stall_speed,
            "stall_window": s.stall_window,
            "env_args": dict(s.env_args),
            "workers": c.worker_count,
            "backend": c.backend,
            "sweep_gain": list(c.factors) if c.factors else None,
        }

    def suite_block(self, name: str) -> dict[str, Any]:
        """The ``suites`` entry of ``results.json`` of one suite: its count, seeds and step budget, and its scenes
        (a sampled suite of more than 10 episodes lists its first 10, with the median safe gain over ``M m1``)."""
        episodes = self.suites[name]
        block: dict[str, Any] = {"episodes": len(episodes), "seeds": [episodes[0].seed, episodes[-1].seed]}
        block["max_steps"] = self.suite_settings(name).max_steps
        if self.suite(name).sampled and len(episodes) > 10:
            block["safe_over_paper_bound_median"] = median_safe_ratio(episodes)
            episodes = episodes[:10]
        block["scenes"] = [_scene_info(e) for e in episodes]
        return block


def safe_ratio(episode: Episode) -> float | None:
    """The auditor's safe gain of an episode's scene over its ``M m1`` (None: unknown, or no obstacles)."""
    scene = episode.scene
    if not isinstance(scene, NavScene) or episode.safe_gain is None:
        return None
    bound = paper_bound(scene)
    return episode.safe_gain / bound if bound > 0 else None


def median_safe_ratio(episodes: Sequence[Episode]) -> float | None:
    """The median of :func:`safe_ratio` over the episodes that have one (None: none has)."""
    ratios = [r for r in map(safe_ratio, episodes) if r is not None]
    return float(np.median(ratios)) if ratios else None


def _scene_info(episode: Episode) -> dict[str, Any]:
    info: dict[str, Any] = {"scene": episode.scene_name, "episode": episode.episode, "seed": episode.seed}
    scene = episode.scene
    if isinstance(scene, NavScene):
        info["paper_bound"] = paper_bound(scene)
        info["safe_gain"] = episode.safe_gain
        info["start"] = list(scene.start) if scene.start is not None else None
        info["goal"] = list(scene.goal)
    return info


def _sb3_default(name: str) -> list[str]:
    """``sb3:PPO:baselines/models/NAME`` when that file exists and stable-baselines3 (the train extra) loads it."""
    import rantzer_envs

    found = [root / MODELS / name for root in (Path.cwd(), Path(rantzer_envs.__file__).resolve().parents[1])]
    ckpt = next((path for path in found if path.is_file()), None)
    if ckpt is None:
        return []
    try:
        import stable_baselines3  # noqa: F401
    except ImportError:
        return []
    try:
        ckpt = ckpt.relative_to(Path.cwd())
    except ValueError:
        pass
    return [f"sb3:PPO:{ckpt}"]


def default_policies(
    env: str, formation: str | None = None, version: int = 1, kinematics: str = "holonomic"
) -> list[str]:
    """The default policies (``docs/bench.md``, "The default run"): the analytic ones and the shipped
    checkpoints in ``baselines/models`` that exist (when stable-baselines3 is installed)."""
    if env == "nav" and kinematics != "holonomic":
        ppo = _sb3_default("ppo-unicycle-RantzerNav-v1.zip") if kinematics == "unicycle" else []
        return ["offset-point:safe", "gradient-tracking:paper", *ppo]
    if env == "formation" and version == 1:
        return ["analytic:paper", "analytic:safe", *_sb3_default(TEAM)]
    if env == "formation":
        return ["analytic:paper", "zero", *_sb3_default(f"ppo-formation-{formation or 'square'}.zip")]
    ppo = [*_sb3_default("ppo-RantzerNav-v1.zip"), *_sb3_default("ppo-RantzerNav-v0.zip")]
    return ["analytic:paper", "analytic:safe", *ppo]


def _policies(config: BenchConfig) -> tuple[tuple[PolicySpec, ...], dict[str, int], list[str]]:
    """The parsed and checked policies, the version of each ``sb3:`` one and the notes on them."""
    version = config.default_env_version
    kinematics = robot_kinematics(dict(config.env_args)) if config.env == "nav" else "holonomic"
    texts = config.policies or default_policies(config.env, config.formation, version, kinematics)
    specs = [parse_policy(t, config.env) for t in texts]
    versions: dict[str, int] = {}
    notes: list[str] = []
    if config.env == "formation" and version == 1 and not config.policies and not _sb3_default(TEAM):
        notes.append(f"no team policy {MODELS / TEAM} (or no stable-baselines3): running the analytic policies only")
    for k, s in enumerate(specs):
        if s.text in (p.text for p in specs[:k]):
            raise ValueError(f"policy {s.text!r}: given twice")
        if s.kind != "sb3":
            if config.env == "nav":
                check_policy_kinematics(s, dict(config.env_args))
            check_policy(s)
            continue
        versions[s.text], how = check_sb3_fits(
            s, config.env, config.formation, dict(config.env_args), config.env_version
        )
        if versions[s.text] != config.default_env_version:
            notes.append(f"{s.text} runs on {env_name(config.env, versions[s.text])} ({how}); same scenes and starts")
    return tuple(specs), versions, notes


def _suites(config: BenchConfig) -> dict[str, tuple[Episode, ...]]:
    ctx = SuiteContext(
        seed=config.seed,
        episodes=config.episodes,
        env_args=config.env_arg_items,
        env_version=config.default_env_version,
        workers=config.worker_count,
    )
    version = config.default_env_version
    if config.env == "formation" and version == 0:
        from rantzer_envs.scenes.formations import formation_spec

        ctx.formation = formation_spec(config.formation or "square")
    names = config.suites
    if names is None:
        defaults = [n for (e, n), s in SUITES.items() if e == config.env and s.default and version in s.env_versions]
        names = [] if config.scene_files else defaults
        if config.env == "formation" and ctx.formation is not None and ctx.formation.start is None:
            names = [n for n in names if n != "preset"]
    suites = {name: SUITES[(config.env, name)].build(ctx) for name in names}
    if config.scene_files:
        suites[FILES_SUITE] = file_suite(config.scene_files, config.episodes, ctx=ctx)
    if not suites:
        raise ValueError("suites=[]: name at least one suite or scene file")
    return suites


def build_plan(config: BenchConfig) -> Plan:
    """Parse and check the policies, draw the suites; ``ValueError`` on any bad input."""
    if config.env_args:  # the env must take them
        try:
            make_env(config.env, dict(config.env_args), config.default_env_version)
        except TypeError as exc:
            raise ValueError(f"env_args: {exc}") from None
    policies, versions, notes = _policies(config)
    plan = Plan(config=config, policies=policies, suites=_suites(config), versions=versions)
    why = " (more obstacles than its table of max_obstacles rows)" if config.env == "nav" else ""
    notes += [
        f"{p.text} runs on {env_name(config.env, plan.env_version(p))}, which does not take the scenes of suite "
        f"{name!r}{why}; it skips that suite"
        for p in policies
        for name in plan.suites
        if not plan.runs(p, name)
    ]
    if config.env == "formation":
        check_team_policies(plan)
    return dataclasses.replace(plan, notes=tuple(notes))


def env_name(env: str, version: int) -> str:
    """``RantzerNav-v1``, ``formation_v0``, ..."""
    return f"RantzerNav-v{version}" if env == "nav" else f"formation_v{version}"


def check_team_policies(plan: Plan) -> None:
    """Every ``sb3:`` policy on ``formation_v1`` takes the observations of the first episode of each suite it runs
    (its engine built with the checkpoint's ``obs_kwargs``); ``ValueError`` in one line otherwise."""
    for p in plan.policies:
        if p.kind != "sb3" or plan.env_version(p) != 1:
            continue
        model = load_sb3(p)
        for name, episodes in plan.suites.items():
            if plan.runs(p, name) and episodes:
                sim = make_sim(episodes[0], plan.settings.env_args, p)
                eng = sim.engine
                where = f"formation_v1 on suite {name!r}"
                check_spaces(p, model, eng.single_observation_space, eng.single_action_space, where)
