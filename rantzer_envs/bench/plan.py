"""From a :class:`~rantzer_envs.bench.config.BenchConfig` to a :class:`Plan`: the policies parsed and checked,
the suites' episodes drawn, the jobs cut; and the ``suites`` block of ``results.json``."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from rantzer_envs.bench.config import BenchConfig
from rantzer_envs.bench.runner import Job, RunSettings, split_jobs
from rantzer_envs.bench.safe_gains import paper_bound
from rantzer_envs.bench.specs import PolicySpec, check_policy, parse_policy
from rantzer_envs.bench.suites import (
    FILES_SUITE,
    SUITES,
    Episode,
    SuiteContext,
    build_suite,
    file_suite,
    is_sampled,
    suite_max_steps,
    suite_versions,
)
from rantzer_envs.bench.versions import checkpoint_version
from rantzer_envs.scenes.model import NavScene

SHIPPED_PPO = Path("baselines") / "models" / "ppo-RantzerNav-v0.zip"
#: The shipped RantzerNav-v1 checkpoint (PPO from scratch), a default policy beside the v0 one.
SHIPPED_PPO_V1 = Path("baselines") / "models" / "ppo-RantzerNav-v1.zip"
#: Episodes per job: batched policies, and policies stepped one env at a time.
DEFAULT_CHUNK = 100
SINGLE_CHUNK = 20


@dataclass(frozen=True)
class Plan:
    """A validated run: what :func:`rantzer_envs.bench.run` executes.

    Attributes
    ----------
    config : BenchConfig
    policies : tuple of PolicySpec
    suites : dict of str to tuple of Episode
    settings : RunSettings
    versions : dict of str to int
        The ``RantzerNav`` version of each ``sb3:`` policy (by spec text); the others run on
        ``config.default_env_version``.
    notes : tuple of str
        What the plan decided that the user should know (the version of each checkpoint and why).
    """

    config: BenchConfig
    policies: tuple[PolicySpec, ...]
    suites: dict[str, tuple[Episode, ...]]
    settings: RunSettings
    versions: dict[str, int] = field(default_factory=dict)
    notes: tuple[str, ...] = ()

    def env_version(self, policy: PolicySpec) -> int:
        """The ``RantzerNav`` version ``policy`` runs on (navigation runs)."""
        return self.versions.get(policy.text, self.config.default_env_version)

    def sampled(self, suite: str) -> bool:
        """Whether ``suite`` is a sampled suite (``random``): plotted and listed only in part."""
        return is_sampled(self.config.env, suite)

    def suite_settings(self, suite: str) -> RunSettings:
        """:attr:`settings` with the suite's own step budget (``forest``) unless ``max_steps`` was given."""
        own = suite_max_steps(self.config.env, suite)
        if own is None or self.config.max_steps is not None:
            return self.settings
        return dataclasses.replace(self.settings, max_steps=own)

    def runs(self, policy: PolicySpec, suite: str) -> bool:
        """Whether ``policy`` runs ``suite``: a navigation policy only on the suites its version takes."""
        return self.config.env != "nav" or self.env_version(policy) in suite_versions(self.config.env, suite)

    def jobs(self, policies: tuple[PolicySpec, ...], *, record: bool) -> list[Job]:
        """Every policy on every suite it runs, cut into jobs of ``chunk`` episodes."""
        out: list[Job] = []
        for policy in policies:
            for name, episodes in self.suites.items():
                if not self.runs(policy, name):
                    continue
                chunk = self.config.chunk or (DEFAULT_CHUNK if policy.batched else SINGLE_CHUNK)
                keep = 0 if not record else (self.config.plot_episodes if self.sampled(name) else len(episodes))
                version = self.env_version(policy) if self.config.env == "nav" else None
                settings = self.suite_settings(name)
                out += split_jobs(policy, episodes, settings, chunk=chunk, record=keep, env_version=version)
        return out

    def config_block(self) -> dict[str, Any]:
        """The ``config`` entry of ``results.json``."""
        c = self.config
        return {
            "env": c.env,
            "env_version": c.default_env_version if c.env == "nav" else None,
            "policy_env_versions": {p.text: self.env_version(p) for p in self.policies} if c.env == "nav" else None,
            "formation": c.formation,
            "episodes": c.episodes,
            "seed": c.seed,
            "suites": list(self.suites),
            "scene_files": list(c.scene_files),
            "max_steps": self.settings.max_steps,
            "stall_speed": self.settings.stall_speed,
            "stall_window": self.settings.stall_window,
            "env_args": dict(self.settings.env_args),
            "workers": c.worker_count,
            "backend": c.backend,
            "sweep_gain": list(c.factors) if c.factors else None,
        }


def shipped_checkpoint(name: str = SHIPPED_PPO.name) -> Path | None:
    """``baselines/models/NAME`` in the working directory or the source checkout, if present."""
    import rantzer_envs

    for root in (Path.cwd(), Path(rantzer_envs.__file__).resolve().parents[1]):
        path = root / SHIPPED_PPO.parent / name
        if path.is_file():
            return path
    return None


def _sb3_default(name: str) -> list[str]:
    ckpt = shipped_checkpoint(name)
    if ckpt is None:
        return []
    try:
        import stable_baselines3  # noqa: F401  (the train extra: without it the checkpoint cannot load)
    except ImportError:
        return []
    try:
        ckpt = ckpt.relative_to(Path.cwd())
    except ValueError:
        pass
    return [f"sb3:PPO:{ckpt}"]


def default_policies(env: str, formation: str | None = None) -> list[str]:
    """The default policies: the analytic ones and the shipped PPO checkpoints that exist (when the ``train``
    extra that loads them is installed).

    Navigation: ``baselines/models/ppo-RantzerNav-v1.zip`` (PPO from scratch on RantzerNav-v1) and
    ``baselines/models/ppo-RantzerNav-v0.zip`` (the imitation warm start; it runs on RantzerNav-v0, from its
    metadata); formation ``PRESET``: ``baselines/models/ppo-formation-PRESET.zip``.
    """
    if env == "formation":
        return ["analytic:paper", "zero", *_sb3_default(f"ppo-formation-{formation or 'square'}.zip")]
    return ["analytic:paper", "analytic:safe", *_sb3_default(SHIPPED_PPO_V1.name), *_sb3_default(SHIPPED_PPO.name)]


def check_env_args(config: BenchConfig) -> None:
    """The env must take ``env_args`` (``ValueError`` naming the bad argument otherwise)."""
    if not config.env_args:
        return
    kwargs = dict(config.env_args)
    try:
        if config.env == "nav":
            from rantzer_envs.envs.nav.single import RantzerNavEnv

            RantzerNavEnv(**kwargs, version=config.default_env_version)
        else:
            from rantzer_envs.envs.formation.env import FormationEnv

            FormationEnv(formation="square", **kwargs)
    except TypeError as exc:
        raise ValueError(f"env_args: {exc}") from None


def _policies(config: BenchConfig) -> tuple[tuple[PolicySpec, ...], dict[str, int], tuple[str, ...]]:
    """The parsed and checked policies, the version of each ``sb3:`` one and the notes on them."""
    texts = config.policies or default_policies(config.env, config.formation)
    specs = [parse_policy(t, config.env) for t in texts]
    seen: set[str] = set()
    versions: dict[str, int] = {}
    notes: list[str] = []
    for s in specs:
        if s.text in seen:
            raise ValueError(f"policy {s.text!r}: given twice")
        seen.add(s.text)
        if s.kind == "sb3":
            found = _check_sb3_spaces(s, config)
            if found is not None:
                versions[s.text], how = found
                if versions[s.text] != config.default_env_version:
                    notes.append(f"{s.text} runs on RantzerNav-v{versions[s.text]} ({how}); same scenes and starts")
        else:
            check_policy(s)
    return tuple(specs), versions, tuple(notes)


def _check_sb3_spaces(spec: PolicySpec, config: BenchConfig) -> tuple[int, str] | None:
    """The checkpoint must take the env's (per-agent) observations and give its 2-d actions.

    Navigation: returns ``(version, how it was found)`` of the checkpoint (:mod:`rantzer_envs.bench.versions`).
    """
    from rantzer_envs.bench.specs import load_sb3

    model = load_sb3(spec)
    env_args = dict(config.env_args)
    found = None
    if config.env == "nav":
        from rantzer_envs.envs.nav.single import RantzerNavEnv

        found = checkpoint_version(spec, model, env_args, config.env_version)
        env: Any = RantzerNavEnv(**env_args, version=found[0])
        obs_space, act_space, name = env.observation_space, env.action_space, f"RantzerNav-v{found[0]}"
    else:
        from rantzer_envs.envs.formation.env import FormationEnv

        env = FormationEnv(formation=config.formation or "square", **env_args)
        agent = env.possible_agents[0]
        obs_space, act_space, name = env.observation_space(agent), env.action_space(agent), "the formation env"
    want_obs, got_obs = obs_space.shape, getattr(model.observation_space, "shape", None)
    want_act, got_act = act_space.shape, getattr(model.action_space, "shape", None)
    if got_obs != want_obs or got_act != want_act:
        raise ValueError(
            f"policy {spec.text!r}: checkpoint {spec.path!r} takes observations {got_obs} and gives actions "
            f"{got_act}; {name} has observations {want_obs} and actions {want_act}"
        )
    return found


def _suites(config: BenchConfig) -> dict[str, tuple[Episode, ...]]:
    ctx = SuiteContext(
        seed=config.seed,
        episodes=config.episodes,
        env_args=config.env_arg_items,
        env_version=config.default_env_version,
        workers=config.worker_count,
    )
    if config.env == "formation":
        from rantzer_envs.scenes.formations import formation_spec

        ctx.formation = formation_spec(config.formation or "square")
    names = config.suites
    if names is None:
        names = [] if config.scene_files else [n for (e, n), s in SUITES.items() if e == config.env and s.default]
        if config.env == "formation" and ctx.formation is not None and ctx.formation.start is None:
            names = [n for n in names if n != "preset"]
    suites = {name: build_suite(config.env, name, ctx) for name in names}
    if config.scene_files:
        suites[FILES_SUITE] = file_suite(config.scene_files, config.episodes, ctx=ctx)
    if not suites:
        raise ValueError("suites=[]: name at least one suite or scene file")
    return suites


def build_plan(config: BenchConfig) -> Plan:
    """Parse and check the policies, draw the suites; ``ValueError`` on any bad input."""
    check_env_args(config)
    settings = RunSettings(
        max_steps=config.step_budget,
        stall_speed=config.stall_speed,
        stall_window=config.stall_window,
        env_args=config.env_arg_items,
    )
    policies, versions, notes = _policies(config)
    plan = Plan(
        config=config,
        policies=policies,
        suites=_suites(config),
        settings=settings,
        versions=versions,
        notes=notes,
    )
    skipped = [
        f"{p.text} runs on RantzerNav-v{plan.env_version(p)}, which does not take the scenes of suite {name!r} "
        f"(more obstacles than its table of max_obstacles rows); it skips that suite"
        for p in policies
        for name in plan.suites
        if not plan.runs(p, name)
    ]
    return dataclasses.replace(plan, notes=(*notes, *skipped)) if skipped else plan


def _scene_info(episode: Episode) -> dict[str, Any]:
    info: dict[str, Any] = {"scene": episode.scene_name, "episode": episode.episode, "seed": episode.seed}
    scene = episode.scene
    if isinstance(scene, NavScene):
        info["paper_bound"] = paper_bound(scene)
        info["safe_gain"] = episode.safe_gain
        info["start"] = list(scene.start) if scene.start is not None else None
        info["goal"] = list(scene.goal)
    return info


def suite_block(episodes: tuple[Episode, ...], sampled: bool, max_steps: int | None = None) -> dict[str, Any]:
    """The ``suites`` entry of ``results.json`` of one suite (a sampled one lists its first 10 scenes), with the
    suite's step budget ``max_steps``."""
    block: dict[str, Any] = {"episodes": len(episodes), "seeds": [episodes[0].seed, episodes[-1].seed]}
    if max_steps is not None:
        block["max_steps"] = max_steps
    if sampled and len(episodes) > 10:
        ratios = [
            e.safe_gain / b
            for e in episodes
            if e.safe_gain is not None and isinstance(e.scene, NavScene)
            for b in [paper_bound(e.scene)]
            if b > 0
        ]
        block["safe_over_paper_bound_median"] = float(np.median(ratios)) if ratios else None
        block["scenes"] = [_scene_info(e) for e in episodes[:10]]
    else:
        block["scenes"] = [_scene_info(e) for e in episodes]
    return block
