"""``rantzer bench`` as a library: compare learned and analytic policies on seeded, paired scenario suites.

>>> from rantzer_envs.bench import BenchConfig, run
>>> results = run(BenchConfig(suites=["paper"], policies=["analytic:k=0.2", "zero"], workers=1))  # doctest: +SKIP

One path from a config to the report (``docs/bench.md``, "From Python"): :class:`BenchConfig` ->
:func:`build_plan` (a :class:`Plan`: policies, suite episodes, jobs) -> the jobs rolled out in processes or
on Ray -> :class:`Results` (rates, Wilson intervals, paired tests) -> table, JSON, CSV and plots. :func:`play`
runs one policy (or a model in memory) on given episodes. Importing this package imports neither torch nor
Stable-Baselines3."""

from rantzer_envs.bench.actors import make_actor, nav_gain
from rantzer_envs.bench.config import DEFAULT_MAX_STEPS, FORMATION_MAX_STEPS, BenchConfig
from rantzer_envs.bench.episodes import Episode, SuiteContext
from rantzer_envs.bench.execute import run
from rantzer_envs.bench.metrics import EpisodeResult, PairedComparison
from rantzer_envs.bench.plan import Plan, build_plan
from rantzer_envs.bench.report import Rate, Results
from rantzer_envs.bench.rollout import RunSettings, play
from rantzer_envs.bench.specs import PolicySpec, check_env_version, check_policy, env_id_version, parse_policy
from rantzer_envs.bench.suites import SUITES, SuiteDef, file_suite, paper_suite, random_episodes, random_suite

__all__ = [
    "DEFAULT_MAX_STEPS", "FORMATION_MAX_STEPS", "SUITES", "BenchConfig", "Episode", "EpisodeResult",
    "PairedComparison", "Plan", "PolicySpec", "Rate", "Results", "RunSettings", "SuiteContext", "SuiteDef",
    "build_plan", "check_env_version", "check_policy", "env_id_version", "file_suite", "make_actor", "nav_gain",
    "paper_suite", "parse_policy", "play", "random_episodes", "random_suite", "run"
]  # fmt: skip
