"""``rantzer dataset``: one line and exit 2 on bad input, a loadable dataset otherwise; the extra is optional."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import minari
import pytest
from dataset_helpers import TEST_ENV_ID

from rantzer_envs.cli import main as rantzer_main
from rantzer_envs.datasets import DEFAULT_ENV_ID, MissingExtraError, default_dataset_id, policy_slug, require_minari
from rantzer_envs.datasets.cli import main as dataset_main


def test_cli_records_a_dataset_loadable_from_out(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "datasets"
    args = ["dataset", "--policy", "analytic:paper", "--episodes", "2", "--out", str(out), "--env-id", TEST_ENV_ID]
    assert rantzer_main([*args, "--max-episode-steps", "30"]) == 0
    line = capsys.readouterr().out.strip()
    assert line.startswith("rantzer/nav-random/analytic-paper-v0: 2 episodes, 60 steps")
    monkeypatch.setenv("MINARI_DATASETS_PATH", str(out))
    dataset = minari.load_dataset("rantzer/nav-random/analytic-paper-v0")
    assert dataset.total_episodes == 2
    assert dataset.storage.metadata["rantzer"]["seeds"] == [0, 1]


@pytest.mark.parametrize(
    ("extra", "needle"),
    [
        (["--policy", "bogus"], "policy 'bogus'"),
        (["--policy", "analytic:k=-1"], "k='-1'"),
        (["--policy", "sb3:PPO:missing.zip"], "missing.zip"),
        (["--policy", "random", "--episodes", "0"], "--episodes"),
        (["--policy", "random", "--seed", "-3"], "--seed"),
        # random-suite seeds are training seeds: the last of 999_999, 1_000_000 is the first evaluation seed
        (["--policy", "random", "--seed", "999999", "--episodes", "2"], "seed=999999"),
        (["--policy", "random", "--action-noise", "2"], "action_noise=2.0"),
        (["--policy", "random", "--suite", "forest"], "--suite"),
        (["--policy", "random", "--observation", "rgb"], "--observation"),
        (["--policy", "random", "--dataset-id", "no-version"], "dataset_id='no-version'"),
        (["--policy", "random", "--env-id", "Nope-v0"], "env_id='Nope-v0'"),
        (["--policy", "random"], "--out"),
    ],
)
def test_cli_bad_input_is_one_line_and_exit_2(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], extra: list[str], needle: str
) -> None:
    argv = ["dataset", "--env-id", TEST_ENV_ID, *extra]
    if needle != "--out":
        argv += ["--out", str(tmp_path / "d")]
    with pytest.raises(SystemExit) as stop:
        code = rantzer_main(argv)
        raise SystemExit(code)
    assert stop.value.code == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1, err
    assert needle in err


def test_existing_dataset_id_is_refused(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    argv = ["--policy", "zero", "--episodes", "1", "--out", str(tmp_path), "--env-id", TEST_ENV_ID]
    assert dataset_main([*argv, "--max-episode-steps", "3"]) == 0
    assert dataset_main([*argv, "--max-episode-steps", "3"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "already exists" in err[0]


def test_missing_minari_names_the_extra(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    monkeypatch.setitem(sys.modules, "minari", None)  # import minari -> ImportError
    with pytest.raises(MissingExtraError, match=r"rantzer-envs\[datasets\]"):
        require_minari()
    argv = ["--policy", "zero", "--episodes", "1", "--out", str(tmp_path), "--env-id", TEST_ENV_ID]
    assert dataset_main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "pip install 'rantzer-envs[datasets]'" in err[0]


def test_importing_the_package_does_not_import_minari() -> None:
    code = (
        "import sys, rantzer_envs.datasets, rantzer_envs.cli; rantzer_envs.cli.build_parser(); "
        "print('minari' in sys.modules)"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip() == "False"


def test_default_ids() -> None:
    assert DEFAULT_ENV_ID == "RantzerNav-v1"
    assert default_dataset_id("random", "analytic:safe") == "rantzer/nav-random/analytic-safe-v0"
    assert default_dataset_id("paper", "analytic:paper=1.5") == "rantzer/nav-paper/analytic-paper-1-5-v0"
    assert policy_slug("sb3:PPO:baselines/models/bc-safe.zip") == "sb3-ppo-bc-safe"
    assert policy_slug("random") == "random"


def test_only_the_adapter_imports_the_benchmark() -> None:
    package = Path(__file__).resolve().parents[2] / "rantzer_envs" / "datasets"
    importers = sorted(p.name for p in package.glob("*.py") if "rantzer_envs.bench" in p.read_text())
    assert importers == ["bench_adapter.py"]
