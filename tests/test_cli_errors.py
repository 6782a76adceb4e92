"""No traceback reaches a user from a documented command (issue 19): bad input gets one line
naming it and exit code 2, a closed standard output exit code 141 (128 + SIGPIPE), each as
``swarm_common.cli`` documents. Every command runs as the user starts it (a subprocess)."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

pytest.importorskip("rclpy")

from swarm_common import cli

ROOT = Path(__file__).resolve().parents[1]
FIG4_1 = ROOT / "swarm_agent_pkg" / "graphs" / "fig4_1.edges"
CAM = ROOT / "vision_localizer_pkg" / "config" / "camera_overhead.yaml"
ARENA = ROOT / "vision_localizer_pkg" / "config" / "arena_epuck.yaml"

#: every documented command (docs/commands.md) as it is started, by its prog name
COMMANDS = {
    "swarm run": ["-m", "swarm_sim_pkg.tools.runner"],
    "swarm demo": ["-m", "swarm_sim_pkg.tools.demo"],
    "swarm join": ["-m", "swarm_sim_pkg.tools.join"],
    "swarm view": ["-m", "swarm_sim_pkg.tools.view"],
    "analyze": ["-m", "swarm_sim_pkg.tools.analyze"],
    "swarm weights": ["-m", "swarm_agent_pkg.tools.weights_cli"],
    "swarm weights-study": ["-m", "swarm_agent_pkg.tools.weights_study"],
    "swarm lambda2": ["-m", "swarm_agent_pkg.tools.lambda2_cli"],
    "swarm localize": ["-m", "swarm_agent_pkg.tools.localize_cli"],
    "probe": ["-m", "epuck_bridge_pkg.tools.probe"],
    "swarm bench": [str(ROOT / "scripts" / "bench.py")],
    "swarm bench-swarm": [str(ROOT / "scripts" / "bench_swarm.py")],
    "swarm bench-bridge": [str(ROOT / "scripts" / "bench_bridge.py")],
    "swarm bench-lambda2": [str(ROOT / "scripts" / "bench_lambda2.py")],
    "swarm bench-formation-radio": [str(ROOT / "scripts" / "bench_formation_radio.py")],
    "swarm compare-backends": [str(ROOT / "scripts" / "compare_backends.py")],
    "swarm bench-camera": [str(ROOT / "scripts" / "bench_camera.py")],
    "swarm bench-multi-host": [str(ROOT / "scripts" / "bench_multi_host.py")],
    "swarm bench-live": [str(ROOT / "scripts" / "bench_live.py")],
    "swarm camera locate": ["-m", "vision_localizer_pkg.camera_cli", "locate"],
    "swarm camera calibrate": ["-m", "vision_localizer_pkg.camera_cli", "calibrate"],
    "swarm profile": [str(ROOT / "scripts" / "profile_run.py")],
    "epuck_offline": [str(ROOT / "scripts" / "epuck_offline.py")],
    "bench_radio": [str(ROOT / "scripts" / "bench_radio.py")],
}


def run(prog: str, *args: str | Path, closed_stdout: bool = False,
        cwd: Path | None = None) -> subprocess.CompletedProcess[str]:
    """Start ``prog``'s command with ``args``; ``closed_stdout``: its stdout a pipe nobody reads
    (the read end closed, as after ``| head`` has exited)."""
    cmd = [sys.executable, *COMMANDS[prog], *map(str, args)]
    if not closed_stdout:
        return subprocess.run(cmd, capture_output=True, text=True, timeout=300, cwd=cwd or ROOT)
    r, w = os.pipe()
    os.close(r)
    try:
        return subprocess.run(cmd, stdout=w, stderr=subprocess.PIPE, text=True, timeout=300, cwd=cwd or ROOT)
    finally:
        os.close(w)


def one_line_error(res: subprocess.CompletedProcess[str], prog: str) -> str:
    """The error line (the last of stderr) after asserting there is no traceback."""
    assert "Traceback" not in res.stderr, res.stderr[-3000:]
    lines = [ln for ln in res.stderr.splitlines() if ln.strip()]
    assert lines, f"{prog}: no message on stderr (exit {res.returncode})"
    assert lines[-1].startswith(f"{prog}: "), lines[-1]
    return lines[-1]


@pytest.mark.parametrize("prog", sorted(COMMANDS))
def test_help_into_a_closed_stdout_is_quiet(prog):
    """Into a closed stdout argparse drops a command's help (its own choice: no output, exit 0)
    and nothing else is said (every parser is also built by the flag-table test below)."""
    res = run(prog, "--help", closed_stdout=True)
    assert res.returncode == 0 and "Traceback" not in res.stderr and "error" not in res.stderr, res.stderr[-3000:]


@pytest.mark.parametrize(("prog", "args"), [
    ("swarm weights", [FIG4_1]),
    ("swarm lambda2", [FIG4_1, "--gains", "thesis", "--rate", "200", "--duration", "0.1"]),
    ("swarm localize", ["--sensors", ROOT / "swarm_agent_pkg" / "sensors" / "fig6_2.sensors", "--target", "100,100",
                        "--duration", "0.2"]),
])
def test_results_into_a_closed_pipe_end_with_141_and_one_line(prog, args):
    """``swarm weights EDGES | head`` and ``swarm lambda2 ... | head`` with head gone."""
    res = run(prog, *args, closed_stdout=True)
    assert res.returncode == cli.BROKEN_PIPE, res.stderr[-3000:]
    assert "broken pipe" in one_line_error(res, prog)


def test_a_fully_closed_stdout_runs_nothing(tmp_path):
    """``cmd >&-``: fd 1 closed at start; the command says so instead of writing into nothing."""
    cmd = [sys.executable, *COMMANDS["swarm weights"], str(FIG4_1)]
    res = subprocess.run(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True, timeout=300,
                         cwd=ROOT, preexec_fn=lambda: os.close(1))
    assert res.returncode == cli.BROKEN_PIPE
    assert "standard output is closed; nothing was run" in one_line_error(res, "swarm weights")


def test_bad_inputs_get_one_line_and_exit_code_2(tmp_path):
    """The inputs that gave tracebacks (issue 19), each with its own line."""
    a_file = tmp_path / "a_file"
    a_file.write_text("x")
    bad_arena = tmp_path / "arena.yaml"
    bad_arena.write_text(ARENA.read_text().replace("DICT_4X4_50", "DICT_4X4_5O"))
    small = tmp_path / "small.png"
    import cv2
    import numpy as np

    cv2.imwrite(str(small), np.zeros((48, 64), np.uint8))
    cases = [
        ("swarm run", ["epuck_experiment", "--seed", "-1", "--out", tmp_path / "r1"], "'--seed' must be an integer"),
        ("swarm run", ["epuck_experiment", "--out", a_file], f"--out {a_file}: exists and is not a directory"),
        ("swarm run", ["no_such_scenario"], "no_such_scenario: not a file and not an installed scenario"),
        ("probe", ["/dev/null", "--timeout", "0"], "--timeout: expected seconds in (0, 600], got 0"),
        ("analyze", ["/nonexistent", "--out", tmp_path / "a"],
         "/nonexistent: not a bag directory (no metadata.yaml; no such directory)"),
        ("swarm demo", ["--seed", "-3", "--out", tmp_path / "d"], "'--seed' must be an integer"),
        ("swarm camera locate", ["--calibration", CAM, "--arena", ARENA, a_file],
         f"{a_file}: not an image OpenCV can read"),
        ("swarm camera locate", ["--calibration", CAM, "--arena", bad_arena, a_file],
         "unknown ArUco dictionary 'DICT_4X4_5O'"),
        ("swarm camera locate", ["--calibration", CAM, "--arena", ARENA, small],
         f"{small}: the image is 64x48 px but the calibration (overhead) is for 1280x960"),
        ("swarm camera calibrate", ["--board", "9x6", "--square", "0.03", "--out", tmp_path / "c.yaml", small, small],
         "calibration needs at least 10 views showing the whole 9x6 board, got 0 of 2"),
        ("swarm camera calibrate", ["--board", "9", "--square", "0.03", "--out", tmp_path / "c.yaml", small],
         "board: expected COLSxROWS"),
        ("swarm run", ["epuck_experiment", "--camera", "0", "--out", tmp_path / "r2"],
         "--camera: only with --backend epuck"),
        ("swarm view", [tmp_path, "--speed", "0"], "--speed: expected a factor > 0, got 0.0"),
        ("swarm view", [tmp_path, "--at", "3"], "--at: only with --png"),
    ]
    for prog, args, needle in cases:
        res = run(prog, *args)
        assert res.returncode == cli.BAD_INPUT, (prog, args, res.stderr[-2000:])
        line = one_line_error(res, prog)
        assert needle in line, (prog, args, line)
    assert not (tmp_path / "r1").exists() and not (tmp_path / "d").exists()


def test_the_flag_tables_of_the_docs_are_the_parsers():
    """docs/commands.md's flag tables and scenario list are generated (scripts/commands_doc.py):
    the page is current, and it has a table for every documented command."""
    res = subprocess.run([sys.executable, str(ROOT / "scripts" / "commands_doc.py"), "--check"],
                         capture_output=True, text=True, timeout=300, cwd=ROOT)
    assert res.returncode == 0, res.stderr[-3000:]
    doc = (ROOT / "docs" / "commands.md").read_text()
    for prog in COMMANDS:
        if prog != "bench_radio":  # a measurement script of docs/radio.md, not a command
            assert f"<!-- BEGIN flags: {prog} -->" in doc, prog
    shipped = sorted(p.stem for p in (ROOT / "swarm_sim_pkg" / "scenarios").glob("*.yaml"))
    assert all(f"| `{name}` |" in doc for name in shipped)


def test_a_bug_is_one_line_exit_4_and_its_traceback_in_a_file(capsys):
    """What no documented input should reach: an unexpected exception (a bug) is one line that
    names the file holding the traceback, exit 4; a ValueError from a validator is bad input."""
    def bug(_argv):
        raise RuntimeError("boom\nsecond line")

    assert cli.run("swarm x", bug) == cli.INTERNAL
    line = capsys.readouterr().err.strip()
    assert line.startswith("swarm x: internal error: RuntimeError: boom; second line (traceback in ")
    path = Path(line.split("traceback in ")[1].split(";")[0])
    assert "RuntimeError: boom" in path.read_text() and "Traceback" in path.read_text()
    path.unlink()

    def bad(_argv):
        raise ValueError("'x' must be a number in [0, 1], got 2")

    assert cli.run("swarm x", bad) == cli.BAD_INPUT
    assert capsys.readouterr().err.strip() == "swarm x: error: 'x' must be a number in [0, 1], got 2"
