"""scripts/gen_results.py: docs/results.md from real ``rantzer bench`` outputs, with no machine path in it."""

from __future__ import annotations

import shlex
import shutil
from pathlib import Path

import pytest
from script_loader import load_script

from rantzer_envs.bench import BenchConfig, run
from rantzer_envs.cli import build_parser

ROOT = Path(__file__).resolve().parents[2]
gen = load_script(ROOT / "scripts" / "gen_results.py", "gen_results")
MODELS = ROOT / "baselines" / "models"


@pytest.fixture(scope="module")
def bench_outputs(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path, str]:
    """Two small real runs: the paper suite with a checkpoint given by an absolute path, and 2 random episodes."""
    tmp = tmp_path_factory.mktemp("gen-results")
    for suffix in (".zip", ".json"):
        shutil.copy(MODELS / f"ppo-RantzerNav-v1{suffix}", tmp / f"ppo-RantzerNav-v1{suffix}")
    ppo = f"sb3:PPO:{tmp / 'ppo-RantzerNav-v1.zip'}"  # an absolute temporary path: must not reach the page
    paper = run(BenchConfig(suites=["paper"], policies=[ppo, "analytic:paper"], workers=1, plots=False))
    paper.write(tmp / "paper")
    rand = run(BenchConfig(suites=["random"], episodes=2, policies=["analytic:paper", "zero"], workers=1, plots=False))
    rand.write(tmp / "random")
    return tmp / "paper", tmp / "random", str(tmp)


def test_page_has_the_tables_of_the_runs(bench_outputs: tuple[Path, Path, str], tmp_path: Path) -> None:
    paper, rand, _ = bench_outputs
    out = tmp_path / "results.md"
    assert gen.main(["--from", str(paper), str(rand / "results.json"), "--out", str(out), "--no-readme"]) == 0
    text = out.read_text(encoding="utf-8")
    # the paper suite: 3 scenes; analytic:paper reaches paper-fig1 only (trapped in the other two)
    assert "| `analytic:paper` | paper | 3 | 33% [6-79] |" in text
    assert "| `sb3:PPO:ppo-RantzerNav-v1.zip` | paper | 3 |" in text  # by file name, outside the repository
    assert "| `zero` | random | 2 | 0% [0-66] |" in text  # the zero action never reaches a goal
    assert "| paper | `ppo-RantzerNav-v1` | `analytic:paper` | 3 |" in text  # a paired test
    summary = text.split("Success per policy and suite")[1].split("## ")[0]
    assert "| policy | paper (3) | random (2) |" in summary
    # the random suite's first two episodes (the episode sampler's scenes): reached, then stalled in a trap
    assert "| `analytic:paper` | 1/3 | 1/2 |" in summary
    assert "| `zero` | - | 0/2 |" in summary


def test_page_names_no_machine_path(bench_outputs: tuple[Path, Path, str], tmp_path: Path) -> None:
    paper, rand, tmp = bench_outputs
    out = tmp_path / "results.md"
    assert gen.main(["--from", str(paper), str(rand), "--out", str(out), "--no-readme"]) == 0
    text = out.read_text(encoding="utf-8")
    assert tmp not in text and str(ROOT) not in text and str(Path.home()) not in text
    assert gen.MACHINE_PATH.search(text) is None
    # the check itself can fail: a path left in a label is refused
    assert gen.MACHINE_PATH.search("`sb3:PPO:/tmp/x/m.zip`") is not None
    assert gen.MACHINE_PATH.search("baselines/models/ppo.zip") is None


def test_shown_commands_parse_and_reproduce_the_runs(bench_outputs: tuple[Path, Path, str], tmp_path: Path) -> None:
    """Each section's command parses with the live parser and names the run's suites and policies."""
    paper, _, _ = bench_outputs
    doc = gen.load(paper)
    args = build_parser().parse_args(shlex.split(gen.run_command(doc))[1:])
    assert args.suite == ["paper"] and args.seed == 0
    assert args.policy == ["sb3:PPO:ppo-RantzerNav-v1.zip", "analytic:paper"]  # a file outside the tree: its name
    for _, run_args in gen.RUNS:  # the runs of the one-command regeneration parse too
        build_parser().parse_args(["bench", *run_args, *gen.COMMON])


def test_readme_summary_is_the_page_summary() -> None:
    """The README's summary table is the one docs/results.md was generated with (one command writes both)."""
    readme = (ROOT / "README.md").read_text(encoding="utf-8")
    block = readme.split(gen.SUMMARY_BEGIN)[1].split(gen.SUMMARY_END)[0].strip()
    page = (ROOT / "docs" / "results.md").read_text(encoding="utf-8")
    assert block and block in page
    assert gen.MACHINE_PATH.search(page) is None


def test_bad_input_exits_2(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert gen.main(["--from", str(tmp_path), "--out", str(tmp_path / "r.md"), "--no-readme"]) == 2
    assert "no results.json" in capsys.readouterr().err
