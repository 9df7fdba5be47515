"""``rantzer audit`` in a subprocess: JSON, PNG, formations, and one-line errors with exit code 2."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from rantzer_envs.cli import main
from rantzer_envs.scenes import gap_trap
from rantzer_envs.scenes.io import dump, nav_scene_to_dict

CONSOLE = Path(sys.executable).with_name("rantzer")


def run(*args: str, console: bool = False) -> subprocess.CompletedProcess[str]:
    cmd = [str(CONSOLE)] if console else [sys.executable, "-m", "rantzer_envs.cli"]
    env = {**os.environ, "MPLBACKEND": "Agg"}
    return subprocess.run([*cmd, *args], capture_output=True, text=True, env=env, timeout=300)


def test_json_output_has_the_documented_keys(tmp_path):
    out = run("audit", "gap-trap", "--gain", "0.2814", "--basins", "300", "--seed", "3", "--json")
    assert out.returncode == 0, out.stderr
    data = json.loads(out.stdout)
    for key in (
        "m1",
        "paper_bound",
        "trace_min",
        "trace_condition_holds",
        "zones_disjoint",
        "safe_gain",
        "critical_points",
        "spurious_minima",
        "trapped_fraction",
        "trapped_ci",
        "samples",
        "gain",
        "verdict",
        "clusters",
    ):
        assert key in data
    assert data["spurious_minima"] >= 1 and data["samples"] == 300


def test_plot_writes_a_png(tmp_path):
    png = tmp_path / "gap.png"
    out = run("audit", "gap-trap", "--gain", "0.28", "--basins", "200", "--plot", str(png))
    assert out.returncode == 0, out.stderr
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert png.stat().st_size > 20_000
    assert "spurious_minima: 1" in out.stdout
    assert "cluster 0: 2 obstacles" in out.stdout and "(TRAPS)" in out.stdout


def test_scene_file_and_formation_preset(tmp_path):
    path = tmp_path / "scene.yaml"
    dump(nav_scene_to_dict(gap_trap()), path)
    out = run("audit", str(path), "--json")
    assert out.returncode == 0, out.stderr
    assert json.loads(out.stdout)["scene"] == "gap-trap"
    out = run("audit", "paper-fig2", "--basins", "20", "--json")
    assert out.returncode == 0, out.stderr
    data = json.loads(out.stdout)
    assert data["kind"] == "formation" and data["samples"] == 20


def test_console_script():
    assert CONSOLE.exists()
    out = run("audit", "paper-fig1", "--gain", "0.2", "--json", console=True)
    assert out.returncode == 0, out.stderr
    assert json.loads(out.stdout)["spurious_minima"] == 0


@pytest.mark.parametrize(
    ("args", "needle"),
    [
        (("audit", "no-such-scene"), "not a preset"),
        (("audit", "gap-trap", "--gain", "-1"), "--gain"),
        (("audit", "gap-trap", "--gain", "abc"), "--gain"),
        (("audit", "gap-trap", "--basins", "-5"), "--basins"),
        (("audit", "gap-trap", "--basins", "many"), "--basins"),
        (("audit", "gap-trap", "--colour"), "unrecognized"),
        (("audit", "gap-trap", "--basins", "5", "--seed", "-1"), "seed"),
        (("audit",), "required"),
        (("frobnicate",), "invalid choice"),
    ],
)
def test_bad_arguments_exit_2_with_one_line(args, needle, capsys):
    """In process (argparse errors raise SystemExit(2), library errors return 2)."""
    try:
        code = main(list(args))
    except SystemExit as exc:
        code = exc.code
    captured = capsys.readouterr()
    assert code == 2
    lines = captured.err.strip().splitlines()
    assert len(lines) == 1 and needle in lines[0], captured.err
    assert captured.out == ""


@pytest.mark.parametrize("args", [("audit", "no-such-scene"), ("audit", "gap-trap", "--gain", "-1")])
def test_bad_arguments_in_a_subprocess(args):
    out = run(*args)
    assert out.returncode == 2
    assert len(out.stderr.strip().splitlines()) == 1
    assert out.stdout == ""


@pytest.mark.parametrize(
    ("text", "needle"),
    [
        ("goal: [0, 0]\nrepulsion: {k_r: 0.01, c: 0.3, d: 1.0}\ncolour: red\n", "unknown key"),
        ("goal: [0, 0\n", "not valid YAML"),
        ("goal: [0, 0]\nrepulsion: {k_r: -1, c: 0.3, d: 1.0}\n", "k_r"),
        ("goal: [0, 0]\n", "missing required"),
        (
            "edges: [[0, 1]]\nrobot_radius: 0.1\nsensing_range: 0.5\nrepulsion: {k_r: 1, c: 0.1, d: 0.2}\n"
            "offsets: [[1, 0]]\nnum_robots: 2\nwings: 2\n",
            "unknown key",
        ),
    ],
)
def test_malformed_scene_files_exit_2(tmp_path, text, needle, capsys):
    path = tmp_path / "bad.yaml"
    path.write_text(text, encoding="utf-8")
    assert main(["audit", str(path)]) == 2
    lines = capsys.readouterr().err.strip().splitlines()
    assert len(lines) == 1 and needle in lines[0], lines


def test_missing_file_exits_2(tmp_path):
    path = tmp_path / "bad.yaml"
    path.write_text("goal: [0, 0\n", encoding="utf-8")
    out = run("audit", str(path))
    assert out.returncode == 2 and len(out.stderr.strip().splitlines()) == 1
    out = run("audit", str(tmp_path / "absent.yaml"))
    assert out.returncode == 2 and len(out.stderr.strip().splitlines()) == 1


def test_offset_audits_the_inflated_scene(capsys):
    from rantzer_envs.audit.report import audit_scene
    from rantzer_envs.scenes.offset import offset_scene

    assert main(["audit", "gap-trap", "--gain", "0.3", "--offset", "0.002", "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    expect = audit_scene(offset_scene(gap_trap(), 0.002), gain=0.3).to_dict()
    plain = audit_scene(gap_trap(), gain=0.3).to_dict()
    assert data["paper_bound"] == pytest.approx(expect["paper_bound"], rel=1e-12)
    assert data["safe_gain"] == pytest.approx(expect["safe_gain"], rel=1e-9)
    assert data["paper_bound"] > plain["paper_bound"]  # the radii grew by the offset


@pytest.mark.parametrize(("offset", "says"), [("0", "--offset='0'"), ("5", "offset=5.0: too large")])
def test_bad_offset_exits_2_with_one_line(offset, says):
    out = run("audit", "gap-trap", "--offset", offset)
    assert out.returncode == 2
    assert says in out.stderr and len(out.stderr.strip().splitlines()) == 1
