"""Compare consensus-weight schemes on one graph: ``./scripts/swarm weights EDGES``.

Prints one JSON object on stdout::

    {"n": 6, "edges": 8, "connected": true, "lambda2": ..., "lambda_max": ...,
     "tau": {"equal": ..., "inverse_degree": ..., "metropolis": ...,
             "optimal": ..., "optimal_nonnegative": ...}}

``n`` is the number of nodes, ``edges`` the number of distinct undirected edges, ``lambda2``
and ``lambda_max`` belong to the equal-weight Laplacian, and each ``tau`` is
``lambda_max / lambda_2`` of that scheme's Laplacian (dimensionless, >= 1, smaller is
faster). A disconnected graph gives ``"connected": false``, ``lambda2`` 0 and null taus.

Inputs:

* ``EDGES``: text file, one ``i j`` pair of 0-based node numbers per line; blank lines and
  ``#`` comments are ignored, a repeated edge counts once. ``n = max node + 1`` unless ``--n``.
* ``--positions FILE``: one ``x y`` per data line (data line ``k`` = node ``k``; blank lines
  and comments skipped), adds ``tau["distance"]`` (Euclidean distance-proportional weights).
* ``--ring N K``: the K-regular ring on N nodes instead of a file; the optimum comes from the
  circulant LP (3.5) and the output adds ``k`` and the optimal ``u_1..u_{K/2}``.

Exit status: 0 on success (also for a disconnected graph), 2 for bad arguments or a
malformed file (the message on stderr names the file and the line).
"""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from swarm_agent_pkg.core.graph import adjacency_from_edges, is_connected, laplacian, spectrum
from swarm_agent_pkg.core.weights import (
    circulant_eigenvalues,
    circulant_lp,
    distance_proportional,
    equal,
    inverse_degree,
    metropolis,
    optimal_lmi,
    tau_of,
)
from swarm_agent_pkg.tools.cli_util import InputError, data_lines, finite_or_none
from swarm_common import cli
from swarm_common.validate import CoreValueError

__all__ = ["InputError", "main", "read_edges", "read_positions", "read_weighted_edges"]

PROG = "swarm weights"




def read_edges(path: Path) -> list[tuple[int, int]]:
    """Distinct undirected edges ``(i, j)``, ``i < j``, of an edge-list file, in file order.

    Raises:
        InputError: for a line that is not two integers, a negative node, a self-loop, or a
            file without edges; the message names the file and the line number.
    """
    return [(i, j) for i, j, _ in _parse_edges(path, weighted=False)]


def read_weighted_edges(path: Path) -> list[tuple[int, int, float]]:
    """Distinct undirected edges ``(i, j, w)``, ``i < j``, of an edge-list file, in file order.

    As :func:`read_edges`, with an optional third column, the edge's weight (a finite number
    > 0, default 1). A repeated edge counts once if it repeats the weight.

    Raises:
        InputError: as :func:`read_edges`, and for a weight that is not a finite number > 0
            or a repeated edge with a different weight.
    """
    return _parse_edges(path, weighted=True)


def _parse_edges(path: Path, *, weighted: bool) -> list[tuple[int, int, float]]:
    edges: list[tuple[int, int, float]] = []
    seen: dict[tuple[int, int], tuple[float, int]] = {}
    for lineno, line in data_lines(path):
        parts = line.split()
        try:
            if len(parts) != 2 and not (weighted and len(parts) == 3):
                raise ValueError
            i, j = int(parts[0]), int(parts[1])
        except ValueError:
            want = "'i j' or 'i j w'" if weighted else "two node numbers 'i j'"
            msg = f"{path}: line {lineno}: expected {want}, got {line!r}"
            raise InputError(msg) from None
        if i < 0 or j < 0:
            raise InputError(f"{path}: line {lineno}: expected node numbers >= 0, got {line!r}")
        if i == j:
            raise InputError(f"{path}: line {lineno}: self-loop {i} {j} (expected two different nodes)")
        w = 1.0
        if len(parts) == 3:
            try:
                w = float(parts[2])
            except ValueError:
                w = float("nan")
            if not (np.isfinite(w) and w > 0.0):
                raise InputError(f"{path}: line {lineno}: expected a weight that is a finite number > 0, "
                                 f"got {parts[2]!r}")
        e = (min(i, j), max(i, j))
        if e in seen:
            if seen[e][0] != w:
                raise InputError(f"{path}: line {lineno}: edge {e[0]} {e[1]} repeated with weight {w:g} "
                                 f"(line {seen[e][1]} gave {seen[e][0]:g})")
            continue
        seen[e] = (w, lineno)
        edges.append((*e, w))
    if not edges:
        raise InputError(f"{path}: line 1: expected at least one edge 'i j', got none (empty/comments only)")
    return edges


def read_positions(path: Path, n: int) -> np.ndarray:
    """``n x 2`` positions from a file with one ``x y`` per data line.

    Raises:
        InputError: for a line that is not two finite numbers or a wrong number of lines.
    """
    rows: list[tuple[float, float]] = []
    last = 0
    for lineno, line in data_lines(path):
        last = lineno
        parts = line.split()
        try:
            if len(parts) != 2:
                raise ValueError
            x, y = float(parts[0]), float(parts[1])
            if not (np.isfinite(x) and np.isfinite(y)):
                raise ValueError
        except ValueError:
            msg = f"{path}: line {lineno}: expected two finite numbers 'x y', got {line!r}"
            raise InputError(msg) from None
        rows.append((x, y))
    if len(rows) != n:
        raise InputError(
            f"{path}: line {max(last, 1)}: expected {n} positions (one per node), got {len(rows)}"
        )
    return np.asarray(rows, dtype=np.float64)


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog=PROG,
        description="Time constants tau = lambda_max / lambda_2 of consensus-weight schemes (JSON).",
    )
    p.add_argument("edges", nargs="?", type=Path, metavar="EDGES", help="edge list: one 'i j' per line")
    p.add_argument("--n", type=int, default=None, metavar="N", help="number of nodes (default: max node + 1)")
    p.add_argument("--positions", type=Path, default=None, metavar="FILE", help="one 'x y' per node")
    p.add_argument("--ring", type=int, nargs=2, default=None, metavar=("N", "K"), help="the K-regular ring")
    p.add_argument("--no-optimal", action="store_true", help="skip the (slow for large n) LMI optimum")
    return p


def _ring_report(n: int, k: int, with_optimal: bool) -> dict[str, object]:
    lam_eq = circulant_eigenvalues(n, np.ones(k // 2))[1:]
    lam_d = circulant_eigenvalues(n, np.arange(1.0, k // 2 + 1))[1:]
    t_eq = float(lam_eq.max() / lam_eq.min())
    tau: dict[str, float | None] = {
        "equal": t_eq,
        "inverse_degree": t_eq,
        "metropolis": t_eq,
        "distance": float(lam_d.max() / lam_d.min()),
        "optimal": None,
        "optimal_nonnegative": None,
    }
    out: dict[str, object] = {
        "n": n,
        "k": k,
        "edges": n * k // 2,
        "connected": True,
        "lambda2": float(lam_eq.min()),
        "lambda_max": float(lam_eq.max()),
        "tau": tau,
    }
    if with_optimal:
        opt = circulant_lp(n, k)
        nonneg = circulant_lp(n, k, nonnegative=True)
        tau["optimal"] = opt.tau
        tau["optimal_nonnegative"] = nonneg.tau
        out["u"] = {"optimal": opt.u.tolist(), "optimal_nonnegative": nonneg.u.tolist()}
    return out


def _graph_report(
    n: int, edges: list[tuple[int, int]], positions: np.ndarray | None, with_optimal: bool
) -> dict[str, object]:
    adj = adjacency_from_edges(n, edges)
    sp = spectrum(laplacian(equal(adj)))
    connected = is_connected(adj) and sp.connected
    keys = ["equal", "inverse_degree", "metropolis", "optimal", "optimal_nonnegative"]
    if positions is not None:
        keys.insert(1, "distance")
    tau: dict[str, float | None] = dict.fromkeys(keys)
    out: dict[str, object] = {
        "n": n,
        "edges": len(edges),
        "connected": connected,
        "lambda2": sp.lambda2 if connected else 0.0,
        "lambda_max": sp.lambda_max,
        "tau": tau,
    }
    if not connected:
        return out
    tau["equal"] = sp.tau
    tau["inverse_degree"] = tau_of(inverse_degree(adj))
    tau["metropolis"] = tau_of(metropolis(adj))
    if positions is not None:
        tau["distance"] = tau_of(distance_proportional(adj, positions))
    if with_optimal and n >= 2:
        tau["optimal"] = optimal_lmi(adj).tau
        tau["optimal_nonnegative"] = optimal_lmi(adj, nonnegative=True).tau
    return out


def _main(argv: Sequence[str] | None = None) -> int:
    """Run the command line; returns the exit status."""
    parser = _parser()
    args = parser.parse_args(argv)
    if (args.edges is None) == (args.ring is None):
        parser.error("give either an EDGES file or --ring N K (exactly one)")
    with_optimal = not args.no_optimal
    try:
        if args.ring is not None:
            if args.n is not None or args.positions is not None:
                parser.error("--ring cannot be combined with --n or --positions")
            n, k = args.ring
            if n < 3 or k % 2 or not 2 <= k <= n - 1:
                parser.error(f"--ring N K: expected N >= 3 and an even K with 2 <= K <= N - 1, got {n} {k}")
            report = _ring_report(n, k, with_optimal)
        else:
            edges = read_edges(args.edges)
            top = max(max(e) for e in edges) + 1
            if args.n is not None and args.n < top:
                parser.error(f"--n: expected at least max node + 1 = {top} (from {args.edges}), got {args.n}")
            n = args.n if args.n is not None else top
            positions = read_positions(args.positions, n) if args.positions is not None else None
            report = _graph_report(n, edges, positions, with_optimal)
    except (InputError, CoreValueError) as exc:
        print(f"{PROG}: error: {exc}", file=sys.stderr)
        return 2
    json.dump(_clean(report), sys.stdout, indent=2)
    sys.stdout.write("\n")
    return 0


def _clean(obj: object) -> object:
    """JSON-safe copy: non-finite floats become null."""
    if isinstance(obj, dict):
        return {k: _clean(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [_clean(v) for v in obj]
    if isinstance(obj, float):
        return finite_or_none(obj)
    return obj


def main(argv: Any = None) -> int:
    """The command line (exit codes and errors: ``swarm_common.cli``)."""
    return cli.run(PROG, _main, argv)


if __name__ == "__main__":
    sys.exit(main())
