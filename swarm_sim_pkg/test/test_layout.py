"""docs/foxglove/swarm-layout.json is what tools/layout.py makes, and names the scene node's topics."""

from __future__ import annotations

import json
from pathlib import Path

from swarm_sim_pkg.tools.layout import build_layout

DOC = Path(__file__).resolve().parents[2] / "docs" / "foxglove" / "swarm-layout.json"  # swarm_sim_pkg/test/ -> root


def test_the_layout_in_docs_is_the_generated_one_and_plots_the_scene_nodes_topics() -> None:
    text = build_layout()
    assert DOC.read_text() == text, "run: python -m swarm_sim_pkg.tools.layout docs/foxglove/swarm-layout.json"
    doc = json.loads(text)
    flat = json.dumps(doc)
    for topic in ("/swarm/markers", "/swarm/formation_error.data[0]", "/swarm/formation_error.data[2]",
                  "/swarm/lambda2.data[0]"):
        assert topic in flat
    panels = []

    def walk(node: object) -> None:
        if isinstance(node, dict):
            if node.get("type") == "panel":
                panels.append(node["panelType"])
            for v in node.values():
                walk(v)
        elif isinstance(node, list):
            for v in node:
                walk(v)

    walk(doc)
    assert sorted(panels) == ["Plot", "Plot", "Plot", "ThreeDee"]
