"""``rantzer bench`` as a library: compare learned and analytic policies on seeded, paired scenario suites.

>>> from rantzer_envs.bench import BenchConfig, run
>>> results = run(BenchConfig(suites=["paper"], policies=["analytic:k=0.2", "zero"], workers=1))  # doctest: +SKIP

The flow: :class:`BenchConfig` (:mod:`~rantzer_envs.bench.config`) -> a :class:`~rantzer_envs.bench.plan.Plan`
of suite episodes (:mod:`~rantzer_envs.bench.suites`, policy specs :mod:`~rantzer_envs.bench.specs`) -> jobs
run in processes or on Ray (:mod:`~rantzer_envs.bench.parallel`, :mod:`~rantzer_envs.bench.runner`) ->
:class:`Results` (rates with Wilson intervals and paired tests, :mod:`~rantzer_envs.bench.metrics`) -> the
table, JSON, CSV (:mod:`~rantzer_envs.bench.report`) and plots (:mod:`~rantzer_envs.bench.plots`).
:mod:`~rantzer_envs.bench.cli` is the command line over :func:`run`. Importing this package imports neither
torch nor Stable-Baselines3.
"""

from rantzer_envs.bench.config import BenchConfig
from rantzer_envs.bench.execute import run
from rantzer_envs.bench.metrics import EpisodeResult, PairedComparison
from rantzer_envs.bench.results import Rate, Results
from rantzer_envs.bench.suites import SUITES, SuiteDef

__all__ = ["SUITES", "BenchConfig", "EpisodeResult", "PairedComparison", "Rate", "Results", "SuiteDef", "run"]
