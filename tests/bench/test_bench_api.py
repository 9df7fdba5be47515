"""The library API: ``run(BenchConfig(...))`` is the CLI's run (to the byte), and its ``Results``."""

from __future__ import annotations

import csv
import dataclasses
import json
from pathlib import Path
from typing import Any

import pytest

from rantzer_envs.bench import SUITES, BenchConfig, Results, SuiteDef, run
from rantzer_envs.bench.metrics import OUTCOMES
from rantzer_envs.bench.report import CSV_COLUMNS
from rantzer_envs.bench.suites import Episode, SuiteContext
from rantzer_envs.scenes import gap_trap
from rantzer_envs.seeding import EVAL_SEED_BASE

POLICIES = ["analytic:k=0.2", "random", "zero"]


@pytest.mark.parametrize("seed", [0, 11])
def test_run_reproduces_the_cli_csv_byte_for_byte(bench: Any, tmp_path: Path, seed: int) -> None:
    args = ["--suite", "paper", "--suite", "random", "--episodes", "4", "--seed", str(seed), "--workers", "1"]
    for p in POLICIES:
        args += ["--policy", p]
    proc = bench([*args, "--no-plots", "--quiet", "--out", "cli"])
    assert proc.returncode == 0, proc.stderr
    config = BenchConfig(suites=["paper", "random"], episodes=4, seed=seed, policies=POLICIES, workers=1, plots=False)
    results = run(config, out=tmp_path / "lib")
    cli = (tmp_path / "cli" / "episodes.csv").read_bytes()
    assert (tmp_path / "lib" / "episodes.csv").read_bytes() == cli
    assert len(cli.splitlines()) == 1 + len(POLICIES) * (3 + 4)
    # any seed works: episode k is reset with the evaluation seed EVAL_SEED_BASE + seed + k
    rows = list(csv.DictReader((tmp_path / "cli" / "episodes.csv").open(encoding="utf-8")))
    assert {int(r["seed"]) for r in rows if r["suite"] == "random"} == set(
        range(EVAL_SEED_BASE + seed, EVAL_SEED_BASE + seed + 4)
    )
    doc = json.loads((tmp_path / "cli" / "results.json").read_text())
    assert doc["config"]["seed"] == seed and results.document["results"] == doc["results"]
    assert results.document["comparisons"] == doc["comparisons"]


def test_results_rates_tests_and_tables(tmp_path: Path) -> None:
    results = run(BenchConfig(suites=["paper"], policies=["analytic:k=0.02", "analytic:k=0.2"], workers=1))
    assert isinstance(results, Results) and results.policies == ["analytic:k=0.02", "analytic:k=0.2"]
    assert not (tmp_path / "results.json").exists()  # nothing written unless asked
    rate = results.rate("analytic:k=0.2", "paper")
    assert rate.n == 3 and rate.low <= rate.value <= rate.high and rate.value == rate.count / 3
    all_rates = results.rates()
    assert sum(all_rates["analytic:k=0.02"]["paper"][o].count for o in OUTCOMES) == 3
    by_scene = {r.scene: r.outcome for r in results.episodes if r.policy == "analytic:k=0.02"}
    assert by_scene["paper-fig1"] == "stalled"  # k_a = 0.02 is trapped on Figure 1, 0.2 is not
    [comparison] = results.comparisons
    assert comparison.n == 3 and comparison.as_dict() == results.document["comparisons"][0]
    records = results.records()
    assert len(records) == 6 and list(records[0]) == list(CSV_COLUMNS)
    columns = results.columns()
    assert list(columns) == list(CSV_COLUMNS) and all(len(v) == 6 for v in columns.values())
    assert "analytic:k=0.2" in results.table() and "McNemar" in results.table()
    written = results.write(tmp_path / "out", plots=False)
    assert [p.name for p in written] == ["results.json", "episodes.csv"]
    with pytest.raises(ValueError, match="outcome='win'"):
        results.rate("analytic:k=0.2", "paper", "win")
    with pytest.raises(ValueError, match="'zero' on suite 'paper'"):
        results.rate("zero", "paper")


def test_a_new_suite_is_one_registry_entry(monkeypatch: pytest.MonkeyPatch) -> None:
    def trap(ctx: SuiteContext) -> tuple[Episode, ...]:
        scene = gap_trap()
        return tuple(Episode("trap-copies", k, s, scene, env_scene=scene) for k, s in enumerate(ctx.seeds()))

    entry = SuiteDef("trap-copies", "nav", trap, sampled=True)
    monkeypatch.setitem(SUITES, ("nav", entry.name), entry)
    results = run(BenchConfig(suites=["trap-copies"], episodes=2, policies=["zero"], workers=1, plots=False))
    assert results.suites == ["trap-copies"] and results.rate("zero", "trap-copies", "stalled").n == 2
    from rantzer_envs.bench.cli import add_arguments
    from rantzer_envs.cli import OneLineParser

    parser = OneLineParser(prog="rantzer bench")
    add_arguments(parser)  # --suite offers it too
    assert parser.parse_args(["--suite", "trap-copies"]).suite == ["trap-copies"]


@pytest.mark.parametrize(
    ("change", "needle"),
    [
        ({"env": "car"}, "env='car'"),
        ({"suites": ["nowhere"]}, "--suite nowhere"),
        ({"env": "formation", "suites": ["paper"]}, "is a nav suite"),
        ({"suites": ["preset"]}, "is a formation suite"),
        ({"episodes": 0}, "episodes=0"),
        ({"episodes": True}, "episodes=True"),
        ({"seed": -3}, "seed=-3"),
        ({"workers": 0}, "workers=0"),
        ({"backend": "dask"}, "backend='dask'"),
        ({"address": "1.2.3.4:5"}, "needs backend='ray'"),
        ({"formation": "square"}, "needs env='formation'"),
        ({"env_args": {"num_envs": 3}}, "num_envs is set by the bench"),
        ({"env_args": {"version": 0}}, "env version is set by env_version"),
        ({"env_version": 2}, "env_version=2: must be one of 0, 1"),
        ({"env_version": True}, "env_version=True"),
        ({"env_version": "1"}, "env_version='1'"),
        ({"env": "formation", "formation": "square", "env_version": 1}, "needs env_version=0"),
        ({"sweep_gain": "1:2"}, "sweep_gain='1:2'"),
        ({"sweep_gain": [0.5, -1.0]}, "sweep_gain factor=-1.0"),
        ({"policies": "zero"}, "policies='zero'"),
        ({"plot_episodes": -1}, "plot_episodes=-1"),
        ({"plots": "yes"}, "plots='yes'"),
    ],
)
def test_config_rejects_bad_values(change: dict[str, Any], needle: str) -> None:
    with pytest.raises(ValueError, match=needle.replace("(", r"\(").replace("[", r"\[")):
        BenchConfig(**change)


def test_config_defaults_are_the_cli_defaults() -> None:
    from rantzer_envs.bench.cli import add_arguments, config_from_args
    from rantzer_envs.cli import OneLineParser

    parser = OneLineParser(prog="rantzer bench")
    add_arguments(parser)
    assert config_from_args(parser.parse_args([])) == BenchConfig()
    c = BenchConfig(suites=("paper", "paper"), env_args={"dt": 0.05})
    assert c.suites == ("paper",) and c.env_args == (("dt", 0.05),)
    assert dataclasses.replace(c, seed=4).seed == 4


def test_a_rewritten_checkpoint_is_read_afresh(tmp_path: Path) -> None:
    """Nothing loaded outlives a run: the same path holding another model gives that model's episodes."""
    import gymnasium as gym
    from stable_baselines3 import PPO

    import rantzer_envs.envs  # noqa: F401  (registers RantzerNav-v0)

    path = tmp_path / "model.zip"
    spec = f"sb3:PPO:{path}"
    config = BenchConfig(suites=["random"], episodes=3, policies=[spec], workers=1, plots=False, max_steps=60)
    paths = []
    for seed in (0, 1):
        env = gym.make("RantzerNav-v0")
        model = PPO("MlpPolicy", env, n_steps=64, batch_size=32, n_epochs=1, seed=seed, device="cpu")
        model.learn(total_timesteps=64)
        model.save(str(path))
        paths.append([r.path_length for r in run(config).episodes])
        if seed == 0:
            assert [r.path_length for r in run(config).episodes] == paths[0]  # deterministic on one model
    assert paths[0] != paths[1]


def test_outside_the_bench_only_the_public_api_is_imported() -> None:
    """The package outside ``rantzer_envs.bench`` and the scripts import only names of ``rantzer_envs.bench``'s
    ``__all__``, never a bench module or an underscore name."""
    import ast

    import rantzer_envs.bench as bench

    root = Path(__file__).resolve().parents[2]
    files = [p for p in (root / "rantzer_envs").rglob("*.py") if "bench" not in p.relative_to(root).parts[1:2]]
    files += sorted((root / "scripts").glob("*.py"))
    seen = set()
    for path in files:
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if isinstance(node, ast.ImportFrom) and (node.module or "").startswith("rantzer_envs.bench"):
                assert node.module == "rantzer_envs.bench", f"{path.name} imports {node.module}"
                names = {a.name for a in node.names}
                assert names <= set(bench.__all__), f"{path.name}: {sorted(names - set(bench.__all__))}"
                seen.add(path.name)
            elif isinstance(node, ast.Import):
                assert not any(a.name.startswith("rantzer_envs.bench.") for a in node.names), path.name
    assert {"evaluation.py", "bench_adapter.py", "bench_speed.py"} <= seen
