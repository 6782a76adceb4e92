"""Running the core's command-line tools as subprocesses, for their tests (imported by the test
files next to it; pytest's prepend import mode puts this folder on the path)."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path
from typing import Any


class Result:
    """A finished run: exit code, stderr and the JSON it printed (None for none)."""

    def __init__(self, proc: subprocess.CompletedProcess[str]) -> None:
        self.code = proc.returncode
        self.err = proc.stderr
        self.out: dict[str, Any] | None = json.loads(proc.stdout) if proc.stdout.strip() else None


def run_tool(module: str, *args: str | Path) -> Result:
    """``python -m swarm_agent_pkg.tools.<module> ARGS``."""
    proc = subprocess.run([sys.executable, "-m", f"swarm_agent_pkg.tools.{module}", *map(str, args)],
                          capture_output=True, text=True, timeout=300)
    return Result(proc)


def write(tmp_path: Path, name: str, text: str) -> Path:
    p = tmp_path / name
    p.write_text(text)
    return p
