"""``rantzer bench``: compare learned and analytic policies on seeded, paired scenario suites.

Modules: :mod:`~rantzer_envs.bench.specs` (policy spec strings),
:mod:`~rantzer_envs.bench.suites` (seeded episodes), :mod:`~rantzer_envs.bench.runner` (rollouts and
outcomes), :mod:`~rantzer_envs.bench.metrics` (rates, intervals, paired tests),
:mod:`~rantzer_envs.bench.output` (table, JSON, CSV, plots), :mod:`~rantzer_envs.bench.parallel`
(processes and Ray) and :mod:`~rantzer_envs.bench.cli`.
Importing this package imports neither torch nor Stable-Baselines3.
"""
