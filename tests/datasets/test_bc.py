"""``baselines/bc.py``: a clone fitted from a recorded dataset, saved as a zip that ``rantzer bench`` loads."""

from __future__ import annotations

import importlib.util
import json
import sys
from pathlib import Path
from types import ModuleType

import pytest

from rantzer_envs.cli import main as rantzer_main
from rantzer_envs.datasets import record_dataset

ROOT = Path(__file__).resolve().parents[2]
#: The env the clone is recorded and benched on (``rantzer bench`` reads it from the clone's JSON).
BENCH_ENV_ID = "RantzerNav-v1"


def load_bc() -> ModuleType:
    spec = importlib.util.spec_from_file_location("baselines_bc", ROOT / "baselines" / "bc.py")
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    sys.modules["baselines_bc"] = module
    spec.loader.exec_module(module)
    return module


def test_bc_fits_the_expert_and_bench_loads_the_zip(
    tmp_path: Path, minari_root: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    record_dataset("analytic:paper", "random", 3, seed=0, env_id=BENCH_ENV_ID, max_episode_steps=100)
    bc = load_bc()
    out = tmp_path / "bc.zip"
    argv = ["--dataset", "rantzer/nav-random/analytic-paper-v0", "--out", str(out), "--epochs", "15"]
    assert bc.main([*argv, "--datasets-root", str(minari_root), "--batch-size", "64"]) == 0
    report = json.loads(out.with_suffix(".json").read_text())
    assert report["samples"] == 300 and report["dataset_policy"] == "analytic:paper"
    assert (report["env"], report["env_version"]) == (BENCH_ENV_ID, 1)  # what rantzer bench steps it on
    assert report["policy_class"] == "GoalFramePolicy"  # the v1 table in the goal frame
    first, last = report["history"][0], report["history"][-1]
    assert last["train_mse"] < 0.25 * first["train_mse"]  # the fit learned the expert's actions
    bench_out = tmp_path / "bench"
    args = ["bench", "--policy", f"sb3:PPO:{out}", "--suite", "random", "--episodes", "2", "--no-plots"]
    assert rantzer_main([*args, "--out", str(bench_out)]) == 0
    assert "sb3:PPO" in capsys.readouterr().out


def test_saved_clone_normalises_raw_observations_inside_the_zip(tmp_path: Path, minari_root: Path) -> None:
    """The input normalisation is part of the saved policy: ``PPO.load(zip)`` on raw observations has the MSE the
    fit reported, and a column that never varies in the data gets the variance floor."""
    import minari
    import numpy as np
    from stable_baselines3 import PPO

    record_dataset("analytic:paper", "random", 2, seed=0, env_id=BENCH_ENV_ID, max_episode_steps=40)
    bc = load_bc()
    out = tmp_path / "bc.zip"
    argv = ["--dataset", "rantzer/nav-random/analytic-paper-v0", "--out", str(out), "--epochs", "2"]
    assert bc.main([*argv, "--datasets-root", str(minari_root), "--net-arch", "32,16", "--network", "mlp"]) == 0
    obs, act = bc.load_pairs(minari.load_dataset("rantzer/nav-random/analytic-paper-v0"))
    stats = bc.normalizer_kwargs(obs)
    assert min(stats["var"]) == bc.VAR_FLOOR  # unused obstacle rows are constant zero in 80 steps
    model = PPO.load(str(out), device="cpu")
    extractor = model.policy.features_extractor
    assert type(extractor).__name__ == "NormalizedFlatten"
    assert np.allclose(extractor.mean.numpy(), stats["mean"], atol=1e-6)
    layers = model.policy.mlp_extractor.policy_net
    assert [layer.out_features for layer in layers if hasattr(layer, "out_features")] == [32, 16]
    # the loaded zip on raw observations gives the held-out MSE the fit reported on the same rows' network
    report = json.loads(out.with_suffix(".json").read_text())
    predicted, _ = model.predict(obs, deterministic=True)
    mse = float(((predicted - act) ** 2).sum(axis=1).mean())
    fitted = report["history"][-1]
    n_hold = report["holdout_samples"]
    expected = (fitted["train_mse"] * (len(obs) - n_hold) + fitted["holdout_mse"] * n_hold) / len(obs)
    assert mse == pytest.approx(expected, rel=1e-3)


@pytest.mark.parametrize(
    ("extra", "needle"),
    [
        (["--dataset", "rantzer/nav-random/none-v0", "--out", "m.zip"], "cannot load it"),
        (["--dataset", "rantzer/nav-random/none-v0", "--out", "m.pt"], "--out='m.pt'"),
        (["--dataset", "x/y-v0", "--out", "m.zip", "--epochs", "0"], "--epochs=0"),
        (["--dataset", "x/y-v0", "--out", "m.zip", "--learning-rate", "-1"], "--learning-rate=-1"),
        (["--dataset", "x/y-v0", "--out", "m.zip", "--net-arch", "64,0"], "--net-arch='64,0'"),
        (["--dataset", "x/y-v0", "--out", "m.zip", "--net-arch", "wide"], "--net-arch='wide'"),
        (["--dataset", "x/y-v0", "--out", "m.zip", "--network", "cnn"], "--network"),
    ],
)
def test_bc_bad_input_is_one_line_and_exit_2(capsys: pytest.CaptureFixture[str], extra: list[str], needle: str) -> None:
    assert load_bc().main(extra) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and needle in err[0], err


def test_clone_of_a_noisy_dataset_fits_the_labels_not_the_perturbed_actions() -> None:
    import minari
    import numpy as np

    from rantzer_envs.datasets.noise import EXPERT_ACTION

    record_dataset("analytic:paper", "random", 2, seed=0, env_id=BENCH_ENV_ID, max_episode_steps=30, action_noise=0.3)
    dataset = minari.load_dataset("rantzer/nav-random/analytic-paper-v0")
    obs, labels = load_bc().load_pairs(dataset)
    episodes = list(dataset.iterate_episodes())
    np.testing.assert_array_equal(obs, np.concatenate([e.observations[:-1] for e in episodes]))
    np.testing.assert_array_equal(labels, np.concatenate([e.infos[EXPERT_ACTION][1:] for e in episodes]))
    assert not np.allclose(labels, np.concatenate([e.actions for e in episodes]))
