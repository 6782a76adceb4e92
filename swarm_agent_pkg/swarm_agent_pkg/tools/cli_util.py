"""What the core's command-line tools share: input files read line by line, progress lines on
stderr for long runs, and JSON numbers (non-finite values become null)."""

from __future__ import annotations

import argparse
import math
import sys
import time
from collections.abc import Callable
from pathlib import Path

__all__ = ["PROGRESS_AFTER_S", "PROGRESS_EVERY_S", "InputError", "Progress", "data_lines", "finite_or_none",
           "nonnegative_int", "ranged"]

#: progress lines start once a run has taken this long (s of wall time), then come this often
PROGRESS_AFTER_S = 3.0
PROGRESS_EVERY_S = 5.0


class InputError(ValueError):
    """A malformed input file; the message names the file and the line."""


def data_lines(path: Path) -> list[tuple[int, str]]:
    """``(line number, text)`` of a text file's lines without ``#`` comments and blank lines."""
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as exc:
        raise InputError(f"{path}: cannot read: {exc.strerror or exc}") from exc
    except UnicodeDecodeError as exc:
        raise InputError(f"{path}: not a UTF-8 text file ({exc.reason})") from exc
    out = []
    for lineno, raw in enumerate(text.splitlines(), start=1):
        line = raw.split("#", 1)[0].strip()
        if line:
            out.append((lineno, line))
    return out


def finite_or_none(x: object) -> float | None:
    """``float(x)``, or None where it is not finite (JSON has no NaN or inf)."""
    if x is None:
        return None
    v = float(x)  # type: ignore[arg-type]
    return v if math.isfinite(v) else None


class Progress:
    """Progress lines ``[prog] label: t / t_end s simulated (p %), s elapsed`` on stderr, once a
    run has taken ``PROGRESS_AFTER_S`` and then every ``PROGRESS_EVERY_S``."""

    def __init__(self, prog: str, t_end: float, label: str = "") -> None:
        self.head = f"[{prog}] {label}: " if label else f"[{prog}] "
        self.t_end = t_end
        self.start = time.perf_counter()
        self.last = self.start + PROGRESS_AFTER_S - PROGRESS_EVERY_S
        self.printed = False

    def at(self, t: float) -> None:
        """The run has simulated ``t`` seconds."""
        now = time.perf_counter()
        if now - self.last >= PROGRESS_EVERY_S:
            self.last = now
            self.printed = True
            print(f"{self.head}{t:.1f} / {self.t_end:g} s simulated ({100.0 * t / self.t_end:.0f} %), "
                  f"{now - self.start:.0f} s elapsed", file=sys.stderr, flush=True)

    def done(self) -> None:
        if self.printed:
            print(f"{self.head}done in {time.perf_counter() - self.start:.1f} s", file=sys.stderr, flush=True)


def ranged(name: str, lo: float, hi: float, unit: str, *, lo_open: bool = True, hi_open: bool = False,
           ) -> Callable[[str], float]:
    """An argparse type: a number in ``(lo, hi]`` (brackets by ``lo_open`` / ``hi_open``); ``hi``
    itself may be inf, then ``inf`` is accepted (e.g. an unlimited radius)."""
    def parse(text: str) -> float:
        try:
            v = float(text)
        except ValueError:
            v = math.nan
        ok = (math.isfinite(v) or (math.isinf(hi) and v == hi)) and (v > lo if lo_open else v >= lo) \
            and (v < hi if hi_open else v <= hi)
        if not ok:
            rng = f"{'(' if lo_open else '['}{lo:g}, {hi:g}{')' if hi_open else ']'}"
            raise argparse.ArgumentTypeError(f"expected {name} in {rng}{unit}, got {text!r}")
        return v

    return parse


def nonnegative_int(text: str) -> int:
    """An argparse type: an integer >= 0."""
    try:
        v = int(text)
    except ValueError:
        v = -1
    if v < 0:
        raise argparse.ArgumentTypeError(f"expected an integer >= 0, got {text!r}")
    return v
