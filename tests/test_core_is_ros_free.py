"""The algorithm core must never import rclpy (nor any ROS message package)."""

from __future__ import annotations

import ast
import pathlib
import subprocess
import sys

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[1]
CORES = {
    "swarm_agent_pkg.core": ROOT / "swarm_agent_pkg" / "swarm_agent_pkg" / "core",
    "swarm_sim_pkg.core": ROOT / "swarm_sim_pkg" / "swarm_sim_pkg" / "core",
    "vision_localizer_pkg.core": ROOT / "vision_localizer_pkg" / "vision_localizer_pkg" / "core",
}
#: ROS-free modules outside the cores that the cores import
SHARED = {"swarm_common.validate": ROOT / "swarm_common" / "swarm_common" / "validate.py"}
MODULES = sorted([*(p for d in CORES.values() for p in d.glob("*.py")), *SHARED.values()])
FORBIDDEN = ("rclpy", "std_msgs", "geometry_msgs", "nav_msgs", "swarm_msgs", "rosgraph_msgs")


def test_core_has_modules():
    names = {p.stem for p in MODULES}
    assert {"estimators", "graph", "validate", "formation", "epuck", "radio", "scenario"} <= names


@pytest.mark.parametrize("path", MODULES, ids=lambda p: f"{p.parent.parent.name}.{p.stem}")
def test_no_ros_import_statements(path):
    tree = ast.parse(path.read_text(), filename=str(path))
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            names = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            names = [node.module or ""]
        else:
            continue
        for name in names:
            assert name.split(".")[0] not in FORBIDDEN, f"{path.name}:{node.lineno} imports {name}"


def test_importing_every_core_module_loads_no_ros():
    mods = ", ".join([*(f"{pkg}.{p.stem}" for pkg, d in CORES.items() for p in sorted(d.glob("*.py"))
                        if p.stem != "__init__"), *SHARED])
    code = (
        f"import sys, importlib\n"
        f"for m in '{mods}'.split(', '): importlib.import_module(m)\n"
        f"bad = [m for m in sys.modules if m.split('.')[0] in {FORBIDDEN!r}]\n"
        f"print(bad); sys.exit(1 if bad else 0)\n"
    )
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert res.returncode == 0, res.stdout + res.stderr
