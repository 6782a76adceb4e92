"""What the stack tests of this folder share: the end-to-end run, made once per session.

``e2e_run`` is tests/data/e2e_epuck.yaml (4 e-pucks, 120 s of sim time, lossy radio, a goal
change, a robot switched off) run by the runner with its lock-step ticks recorded. The tests of
test_end_to_end.py read its bag, and test_multi_host.py takes it as the single-host run of the
same seed that a run spread over two hosts must equal up to its first event. Its users are one
work unit (the root conftest.py groups them), so the run happens once, on one worker.
"""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
E2E_SCENARIO = ROOT / "tests" / "data" / "e2e_epuck.yaml"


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
    out = tmp_path_factory.mktemp("e2e")
    res = run_e2e(out, "--record-lockstep", domain=ros_domains.take())
    assert res.returncode == 0, res.stderr[-3000:]
    return out, res
