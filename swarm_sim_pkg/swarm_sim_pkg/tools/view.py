"""``./scripts/swarm view DIR_OR_BAG``: a recorded run served to Foxglove, as the live view serves a run.

Reads the bag (a run's output directory, its ``bag`` directory, or any rosbag2 MCAP bag) and
serves every topic over the Foxglove WebSocket protocol (``foxglove_out.FoxgloveOut``) with the
bag's own schemas, each message at its recorded time, ``--speed`` times real time, the bag's
time broadcast as the app's clock. By default playback starts once a client has subscribed to
a channel (so nothing is played to nobody); it ends at the bag's end and the server stays up
until Ctrl-C (``--loop``: from the start again; ``--exit``: stop at the end). Progress goes to
standard error every 10 s of bag time. The same scene opens without this command: the Foxglove
app opens the bag's ``.mcap`` file directly (docs/viewing.md).
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path
from typing import Any

from rosbags.rosbag2 import Reader

from swarm_common import cli
from swarm_sim_pkg.foxglove_out import FoxgloveOut

PROGRESS_S = 10.0


def bag_dir(arg: str) -> Path:
    """The bag directory ``arg`` names: a bag itself, or a run's output directory holding ``bag``."""
    p = Path(arg)
    if not p.exists():
        raise FileNotFoundError(f"DIR_OR_BAG: no such file or directory: {p}")
    if p.is_file() and p.suffix == ".mcap":
        p = p.parent
    for cand in (p, p / "bag"):
        if (cand / "metadata.yaml").is_file():
            return cand
    raise ValueError(f"DIR_OR_BAG: expected a rosbag2 bag (a directory with metadata.yaml) or a run's output "
                     f"directory with bag/, got {p}")


def serve(out: FoxgloveOut, bag: Path, *, speed: float, wait: bool, say: Any = None) -> int:
    """Play ``bag`` once into ``out`` at ``speed``; the number of messages served."""
    say = say or (lambda m: print(f"[view] {m}", file=sys.stderr, flush=True))
    with Reader(bag) as reader:
        for c in reader.connections:
            out.advertise(c.topic, c.msgtype, c.msgdef.data or None)
        if wait:
            say(f"waiting for a viewer on {out.url}")
            while not any(out.watched(t) for t in out.channels):
                time.sleep(0.05)
        t0 = reader.start_time
        end_s = (reader.end_time - t0) / 1e9
        wall0 = time.monotonic()
        next_note = 0.0
        n = 0
        for conn, t_ns, raw in reader.messages():
            due = wall0 + (t_ns - t0) / 1e9 / speed
            ahead = due - time.monotonic()
            if ahead > 0:
                time.sleep(ahead)
            out.time(t_ns)
            out.log(conn.topic, bytes(raw), t_ns)
            n += 1
            t = (t_ns - t0) / 1e9
            if t >= next_note:
                say(f"bag time {t:6.1f} / {end_s:.1f} s")
                next_note += PROGRESS_S
    return n


def scene_png(bag: Path, png: Path, at: float | None) -> Path:
    """The ``/swarm/markers`` scene at ``at`` s of bag time (the first one at or after it; None:
    the last) drawn to ``png`` (``plots.plot_scene``)."""
    from swarm_sim_pkg import bagio, plots

    t0 = None
    chosen = None
    for _, t_ns, msg in bagio.read_bag(bag, topics=["/swarm/markers"]):
        t0 = t_ns if t0 is None else t0
        chosen = (t_ns, msg)
        if at is not None and (t_ns - t0) / 1e9 >= at:
            break
    if chosen is None:
        raise ValueError(f"DIR_OR_BAG: {bag} holds no /swarm/markers (a run before the scene node?)")
    t = (chosen[0] - (t0 or 0)) / 1e9
    return plots.plot_scene(chosen[1], png, title=f"/swarm/markers at t = {t:.1f} s ({bag.parent.name})")


def _main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="swarm view", description=__doc__.splitlines()[0])
    ap.add_argument("bag", metavar="DIR_OR_BAG", help="a run's output directory, its bag directory, or an .mcap file")
    ap.add_argument("--speed", type=float, default=1.0, help="bag seconds per wall second (default 1)")
    ap.add_argument("--port", type=int, default=8765, help="WebSocket port (default 8765; 0: any free one)")
    ap.add_argument("--host", default="127.0.0.1", help="address to listen on (default 127.0.0.1)")
    ap.add_argument("--no-wait", action="store_true", help="play at once, not when the first viewer subscribes")
    ap.add_argument("--loop", action="store_true", help="play again from the start at the end")
    ap.add_argument("--exit", action="store_true", help="stop at the bag's end (default: keep serving)")
    ap.add_argument("--png", type=Path, default=None, metavar="FILE",
                    help="no server: draw the scene (/swarm/markers, from above) to FILE and exit")
    ap.add_argument("--at", type=float, default=None, metavar="T",
                    help="--png: the scene at T s of bag time (default: the last)")
    args = ap.parse_args(argv)
    if args.at is not None and args.png is None:
        raise ValueError("--at: only with --png")
    if not args.speed > 0:
        raise ValueError(f"--speed: expected a factor > 0, got {args.speed}")
    if not 0 <= args.port <= 65535:
        raise ValueError(f"--port: expected 0-65535, got {args.port}")
    bag = bag_dir(args.bag)
    if args.png is not None:
        print(scene_png(bag, args.png, args.at))
        return cli.OK
    out = FoxgloveOut(host=args.host, port=args.port, name=f"swarm view {bag}")
    print(f"[view] serving {bag} on {out.url} (Foxglove: Open connection, Foxglove WebSocket)", file=sys.stderr,
          flush=True)
    try:
        while True:
            n = serve(out, bag, speed=args.speed, wait=not args.no_wait)
            print(f"[view] played {n} messages", file=sys.stderr, flush=True)
            if args.exit:
                return cli.OK
            if not args.loop:
                print("[view] at the end of the bag; Ctrl-C to stop", file=sys.stderr, flush=True)
                while True:
                    time.sleep(3600)
    finally:
        out.close()


def main(argv: Any = None) -> int:
    """The command line (exit codes and errors: ``swarm_common.cli``)."""
    return cli.run("swarm view", _main, argv)


if __name__ == "__main__":
    sys.exit(main())
