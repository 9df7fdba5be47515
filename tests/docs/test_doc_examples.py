"""Every ```python block of README.md and docs/ runs, every ```yaml block loads, every command parses."""

from __future__ import annotations

import shlex
import time
from pathlib import Path

import pytest
import yaml
from doc_blocks import (
    NO_RUN,
    ROOT,
    Block,
    blocks,
    expected_output,
    output_matches,
    shell_commands,
    unmarked_print_comments,
)

PYTHON = blocks("python")
YAML = blocks("yaml")
BASH = [
    b
    for b in blocks()
    if b.lang in ("", "bash", "sh", "console")
    and any(c.startswith(("rantzer ", "python baselines/")) for c in shell_commands(b))
]


def test_blocks_found() -> None:
    # guards the extraction itself: the README has several examples of each kind
    readme = [b for b in PYTHON if b.path.name == "README.md"]
    assert len(readme) >= 6
    assert len(YAML) >= 3
    assert len(BASH) >= 3


def test_few_blocks_skipped() -> None:
    skipped = [b.id for b in PYTHON if NO_RUN in b.flags.split()]
    assert len(skipped) <= 2, skipped
    unknown = [b.id for b in PYTHON if b.flags and b.flags != NO_RUN]
    assert not unknown, f"unknown info-string flags (only {NO_RUN!r}): {unknown}"


@pytest.mark.parametrize("block", [b for b in PYTHON if NO_RUN not in b.flags.split()], ids=lambda b: b.id)
def test_python_block_runs(
    block: Block, tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    monkeypatch.setenv("MPLBACKEND", "Agg")
    monkeypatch.setenv("SDL_VIDEODRIVER", "dummy")
    (tmp_path / "baselines").symlink_to(ROOT / "baselines")  # examples load the shipped checkpoints
    monkeypatch.chdir(tmp_path)
    code = compile(block.text, block.id, "exec")
    t0 = time.perf_counter()
    exec(code, {"__name__": "__main__"})  # as a script would run it
    assert time.perf_counter() - t0 < 60.0, f"{block.id}: examples must stay fast"
    printed = capsys.readouterr().out
    missing = output_matches(expected_output(block), printed)
    assert missing is None, f"{block.id}: prints no line matching '# -> {missing}'; it printed:\n{printed}"


def test_shown_outputs_are_marked() -> None:
    """An output shown in a comment is an ``# -> `` mark (checked above), never an unchecked comment."""
    unmarked = {b.id: unmarked_print_comments(b) for b in PYTHON if unmarked_print_comments(b)}
    assert unmarked == {}
    assert sum(len(expected_output(b)) for b in PYTHON if b.path.name == "README.md") >= 8


def test_output_check_can_fail() -> None:
    assert output_matches(["a ... c", "d"], "x\na b c\nd\n") is None
    assert output_matches(["d", "a ... c"], "a b c\nd\n") == "a ... c"  # order matters
    assert output_matches(["(8, 34)"], "(8, 35)") == "(8, 34)"


@pytest.mark.parametrize("block", YAML, ids=lambda b: b.id)
def test_yaml_block_loads(block: Block, tmp_path: Path) -> None:
    from rantzer_envs.scenes.io import load_formation, load_nav_scene

    data = yaml.safe_load(block.text)
    path = tmp_path / "example.yaml"
    path.write_text(block.text, encoding="utf-8")
    if "edges" in data:
        spec = load_formation(path)
        assert len(spec.edges) == len(data["edges"])
        if spec.start is not None or spec.arena is not None:
            from rantzer_envs import formation_v0

            formation = formation_v0.parallel_env(formation=path)
            observations, _ = formation.reset(seed=0)
            assert set(observations) == set(formation.possible_agents)
    else:
        import gymnasium as gym

        scene = load_nav_scene(path)
        assert len(scene.radii) == len(data["obstacles"])
        env = gym.make("RantzerNav-v0", scene=path)
        obs, _ = env.reset(seed=0)
        assert env.observation_space.contains(obs)


@pytest.mark.parametrize("block", BASH, ids=lambda b: b.id)
def test_commands_parse(block: Block) -> None:
    """Each ``rantzer ...`` and ``python baselines/train.py ...`` line parses with the live parser."""
    import importlib.util

    from rantzer_envs.cli import build_parser

    spec = importlib.util.spec_from_file_location("train", ROOT / "baselines" / "train.py")
    assert spec is not None and spec.loader is not None
    train = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(train)
    for command in shell_commands(block):
        argv = shlex.split(command)
        if argv[0] == "rantzer":
            parser, args = build_parser(), argv[1:]
        elif argv[:2] == ["python", "baselines/train.py"]:
            parser, args = train.build_parser(), argv[2:]
        else:
            continue
        try:
            parser.parse_args(args)
        except SystemExit as exc:  # argparse exits 2 on an unknown or malformed option
            pytest.fail(f"{block.id}: {command!r} does not parse (exit {exc.code})")
