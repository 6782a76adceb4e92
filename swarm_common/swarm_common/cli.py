"""Exit codes of the stack's commands and the wrapper every command line runs under. ROS-free.

Every documented command (``./scripts/swarm SUBCOMMAND``, the tools' ``ros2 run`` executables)
ends with one of these codes and never shows a user a traceback:

====  =====================================================================================
code  meaning
====  =====================================================================================
0     done (``--check``: every phase met its thresholds)
1     ``--check``: a phase missed its thresholds (the results are still written)
2     bad input: a value, file or argument the command refuses (one line names it)
3     a process of the run died before the run's end (its name and log are given)
4     an internal error (a bug): one line, the traceback in a file to report
130   interrupted (Ctrl-C, SIGINT); what was recorded is kept
141   standard output closed before the output was written (``| head``; 128 + SIGPIPE)
====  =====================================================================================
"""

from __future__ import annotations

import contextlib
import os
import sys
import tempfile
import time
import traceback
from collections.abc import Callable
from typing import Any

__all__ = ["BAD_INPUT", "BROKEN_PIPE", "CHECK_FAILED", "INTERNAL", "INTERRUPTED", "OK", "PROCESS_DIED", "run"]

OK = 0
CHECK_FAILED = 1
BAD_INPUT = 2
PROCESS_DIED = 3
INTERNAL = 4
INTERRUPTED = 130
BROKEN_PIPE = 141

#: errors that are the user's input, not a bug: the stack's validators raise ValueError
#: subclasses (CoreValueError, ScenarioError, ...); a missing or unwritable path is an OSError
BAD_INPUT_ERRORS: tuple[type[BaseException], ...] = (ValueError, FileNotFoundError, FileExistsError,
                                                       IsADirectoryError, NotADirectoryError, PermissionError)


def _say(prog: str, msg: str) -> None:
    with contextlib.suppress(OSError, ValueError, AttributeError):  # stderr closed too: nothing left to tell
        print(f"{prog}: {msg}", file=sys.stderr, flush=True)


def _drop_stdout() -> None:
    """Point fd 1 at /dev/null so the interpreter's final flush of a closed pipe stays quiet."""
    try:
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, 1)
        os.close(devnull)
    except OSError:
        pass


def run(prog: str, main: Callable[[Any], int], argv: Any = None) -> int:
    """Run ``main(argv)`` and turn what escapes it into one line on stderr and an exit code.

    argparse's own exits (``--help``, usage errors: code 2) pass through; a closed standard
    output is 141, Ctrl-C 130, a ``ValueError`` or a path error 2 (``BAD_INPUT_ERRORS``), anything
    else 4 with the traceback written to a file whose name the line gives.
    """
    if sys.stdout is None:  # started with fd 1 closed (`cmd >&-`): the output would vanish
        _say(prog, "error: standard output is closed; nothing was run (redirect it, e.g. > /dev/null)")
        return BROKEN_PIPE
    try:
        rc = main(argv)
        sys.stdout.flush()  # a pipe closed early shows here rather than at exit
        return rc
    except BrokenPipeError:
        _drop_stdout()
        _say(prog, "error: standard output was closed before all output was written (broken pipe)")
        return BROKEN_PIPE
    except KeyboardInterrupt:
        _say(prog, "interrupted")
        return INTERRUPTED
    except SystemExit as exc:  # argparse: --help (0) and usage errors (2)
        if exc.code is None or isinstance(exc.code, int):
            try:
                sys.stdout.flush()
            except BrokenPipeError:
                _drop_stdout()
                _say(prog, "error: standard output was closed before all output was written (broken pipe)")
                return BROKEN_PIPE
            return int(exc.code or 0)
        _say(prog, f"error: {exc.code}")
        return BAD_INPUT
    except BAD_INPUT_ERRORS as exc:
        _say(prog, f"error: {_one_line(exc)}")
        return BAD_INPUT
    except Exception as exc:
        fd, path = tempfile.mkstemp(prefix=f"{prog.replace(' ', '-')}-{time.strftime('%Y%m%d-%H%M%S')}-",
                                    suffix=".traceback.txt")
        with os.fdopen(fd, "w") as f:
            traceback.print_exc(file=f)
        _say(prog, f"internal error: {type(exc).__name__}: {_one_line(exc)} (traceback in {path}; please report it)")
        return INTERNAL


def _one_line(exc: BaseException) -> str:
    text = str(exc) or type(exc).__name__
    if isinstance(exc, OSError) and exc.filename is not None and exc.strerror:
        text = f"{exc.filename}: {exc.strerror}"
    return "; ".join(part.strip() for part in text.splitlines() if part.strip())
