"""The Foxglove layout of a run (docs/foxglove/swarm-layout.json), made with the SDK's layout types.

A 3D panel on ``/swarm/markers`` seen from above (2D, frame ``world``), beside three plots:
the goal error e, the centroid and covariance errors (``/swarm/formation_error``, the scene
node's), and the agents' lambda_2 estimates (``/swarm/lambda2``, one series per robot of the
first ``LAMBDA2_ROBOTS``). ``python -m swarm_sim_pkg.tools.layout [PATH]`` writes it; the test
suite checks that the file in docs/ is what this makes.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import foxglove.layouts as fl

LAMBDA2_ROBOTS = 8


def build_layout() -> str:
    """The layout as Foxglove's JSON (indented, for a readable diff)."""
    scene = fl.ThreeDeePanel(title="arena (/swarm/markers)", config=fl.ThreeDeeConfig(
        follow_tf="world", fixed_frame="world", follow_mode="follow-none",
        camera_state=fl.ThreeDeeCameraState(perspective=False, distance=3.0, phi=0.0, theta_offset=0.0,
                                            target=(0.0, 0.0, 0.0), target_offset=(0.0, 0.0, 0.0)),
        topics={"/swarm/markers": fl.BaseRendererRosMarkerTopicSettings(visible=True)}))

    def plot(title: str, series: list[tuple[str, str]]) -> fl.PlotPanel:
        return fl.PlotPanel(title=title, config=fl.PlotConfig(
            paths=[fl.PlotSeries(value=v, label=label, timestamp_method="receiveTime") for v, label in series],
            show_legend=True))

    err = "/swarm/formation_error.data"
    plots = fl.SplitContainer(direction="column", items=[
        fl.SplitItem(proportion=1, content=plot("goal error e", [(f"{err}[0]", "e (SI)")])),
        fl.SplitItem(proportion=1, content=plot("centroid (m) and covariance errors",
                                                [(f"{err}[1]", "centroid error (m)"),
                                                 (f"{err}[2]", "covariance error (relative)")])),
        fl.SplitItem(proportion=1, content=plot("lambda_2 estimates", [
            (f"/swarm/lambda2.data[{i}]", f"robot {i}") for i in range(LAMBDA2_ROBOTS)])),
    ])
    layout = fl.Layout(content=fl.SplitContainer(direction="row", items=[
        fl.SplitItem(proportion=3, content=scene), fl.SplitItem(proportion=2, content=plots)]))
    return json.dumps(json.loads(layout.to_json()), indent=2) + "\n"


def main(argv: list[str] | None = None) -> int:
    args = sys.argv[1:] if argv is None else argv
    path = Path(args[0]) if args else Path("docs/foxglove/swarm-layout.json")
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(build_layout())
    print(path)
    return 0


if __name__ == "__main__":
    sys.exit(main())
