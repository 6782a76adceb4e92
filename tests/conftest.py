"""What the stack tests of this folder share: the end-to-end run, made once per session.

``e2e_run`` is tests/data/e2e_epuck.yaml (4 e-pucks, 120 s of sim time, lossy radio, a goal
change, a robot switched off) run by the runner with its lock-step ticks recorded and its live
view on (``--live``), watched by a stock Foxglove client (tests/foxglove_client) from the start:
the client's output is ``live_client.jsonl`` beside the run's folder. The tests of
test_end_to_end.py read its bag, test_live_view.py the bag's scene and what the client saw, and
test_multi_host.py takes it as the single-host run of the same seed that a run spread over two
hosts must equal up to its first event. Its users are one work unit (the root conftest.py
groups them), so the run happens once, on one worker.
"""

from __future__ import annotations

import os
import shutil
import socket
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
E2E_SCENARIO = ROOT / "tests" / "data" / "e2e_epuck.yaml"
FOXGLOVE_CLIENT = ROOT / "tests" / "foxglove_client" / "client.mjs"
LIVE_TOPICS = ("/swarm/markers", "/epuck_0/odom")
LIVE_COUNT = 30  # messages per topic the live client takes


def free_port() -> int:
    """A TCP port of 127.0.0.1 that was free a moment ago."""
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def foxglove_client(port: int, out: Path, *, count: int = LIVE_COUNT, timeout: float = 600.0,
                    retry: float = 300.0) -> subprocess.Popen[str]:
    """The stock Foxglove client (node) on ``ws://127.0.0.1:port``, taking ``count`` messages of
    each of ``LIVE_TOPICS``, its JSON lines (tests/foxglove_client/client.mjs) into the file
    ``out`` (a file, not a pipe: nobody reads a pipe while the run goes on) and its stderr into
    ``out`` with ``.stderr`` appended."""
    node = shutil.which("node")
    assert node is not None, "the live-view tests need Node.js >= 20 (node on PATH)"
    with open(out, "w") as fh, open(f"{out}.stderr", "w") as err:
        return subprocess.Popen([node, str(FOXGLOVE_CLIENT), "--url", f"ws://127.0.0.1:{port}", "--topics",
                                 ",".join(LIVE_TOPICS), "--count", str(count), "--timeout", str(timeout),
                                 "--retry", str(retry)], stdout=fh, stderr=err, text=True)


def run_e2e(out: Path, *extra: str, domain: int, timeout: float = 900.0) -> subprocess.CompletedProcess[str]:
    env = dict(os.environ, SWARM_DOMAIN_ID=str(domain))
    return subprocess.run([sys.executable, "-m", "swarm_sim_pkg.tools.runner", str(E2E_SCENARIO), "--out", str(out),
                           "--speed", "100", "--quiet", *extra], capture_output=True,
                          text=True, timeout=timeout, env=env)


@pytest.fixture(scope="session")
def e2e_run(tmp_path_factory: pytest.TempPathFactory, ros_domains) -> tuple[Path, subprocess.CompletedProcess[str]]:
    """The end-to-end run's output folder and the runner's result; all agents in one process (the
    default), lock-step ticks recorded."""
    pytest.importorskip("rclpy")
    out = tmp_path_factory.mktemp("e2e") / "run"  # the client's files beside it
    port = free_port()
    client = foxglove_client(port, out.parent / "live_client.jsonl")
    try:
        res = run_e2e(out, "--record-lockstep", "--live", "--port", str(port), domain=ros_domains.take())
        try:
            client.wait(timeout=30.0)
        except subprocess.TimeoutExpired:
            client.kill()
            client.wait()
    finally:
        if client.poll() is None:
            client.kill()
    (out.parent / "live_client.exit").write_text(str(client.returncode))
    assert res.returncode == 0, res.stderr[-3000:]
    return out, res
