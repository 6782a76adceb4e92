"""Write the flag tables and the list of installed scenarios in docs/commands.md from the code.

Each table sits between ``<!-- BEGIN flags: PROG -->`` and ``<!-- END flags -->`` and is made
from PROG's own argparse parser (flag, default, meaning = its ``help``), the scenario list
between ``<!-- BEGIN scenarios -->`` and ``<!-- END scenarios -->`` from the scenario files
shipped with swarm_sim_pkg (name and ``description``). So the page cannot drift from the
commands: ``--check`` exits 1 when it would change anything (a test runs it).

    ./scripts/swarm exec python scripts/commands_doc.py          # rewrite docs/commands.md
    ./scripts/swarm exec python scripts/commands_doc.py --check  # exit 1 if it is stale
"""

from __future__ import annotations

import argparse
import importlib
import importlib.util
import re
import sys
from pathlib import Path
from types import ModuleType
from typing import Any

import yaml

ROOT = Path(__file__).resolve().parents[1]
DOC = ROOT / "docs" / "commands.md"
SCENARIOS = ROOT / "swarm_sim_pkg" / "scenarios"

#: prog -> the module (or script) whose ``_main`` builds its parser (``"module COMMAND"``: called with ``[COMMAND]``)
SOURCES = {
    "swarm demo": "swarm_sim_pkg.tools.demo",
    "swarm run": "swarm_sim_pkg.tools.runner",
    "swarm join": "swarm_sim_pkg.tools.join",
    "swarm view": "swarm_sim_pkg.tools.view",
    "swarm weights": "swarm_agent_pkg.tools.weights_cli",
    "swarm weights-study": "swarm_agent_pkg.tools.weights_study",
    "swarm lambda2": "swarm_agent_pkg.tools.lambda2_cli",
    "swarm localize": "swarm_agent_pkg.tools.localize_cli",
    "swarm bench": "scripts/bench.py",
    "swarm bench-swarm": "scripts/bench_swarm.py",
    "swarm profile": "scripts/profile_run.py",
    "swarm bench-bridge": "scripts/bench_bridge.py",
    "swarm bench-lambda2": "scripts/bench_lambda2.py",
    "swarm bench-formation-radio": "scripts/bench_formation_radio.py",
    "swarm bench-camera": "scripts/bench_camera.py",
    "swarm bench-multi-host": "scripts/bench_multi_host.py",
    "swarm bench-live": "scripts/bench_live.py",
    "swarm compare-backends": "scripts/compare_backends.py",
    "swarm camera locate": "vision_localizer_pkg.camera_cli locate",
    "swarm camera calibrate": "vision_localizer_pkg.camera_cli calibrate",
    "swarm camera markers": "vision_localizer_pkg.camera_cli markers",
    "swarm camera render": "vision_localizer_pkg.camera_cli render",
    "probe": "epuck_bridge_pkg.tools.probe",
    "analyze": "swarm_sim_pkg.tools.analyze",
    "epuck_offline": "scripts/epuck_offline.py",
}


class _Parser(BaseException):
    def __init__(self, parser: argparse.ArgumentParser) -> None:
        super().__init__()
        self.parser = parser


def _load(source: str) -> ModuleType:
    if source.endswith(".py"):
        spec = importlib.util.spec_from_file_location(f"_doc_{Path(source).stem}", ROOT / source)
        assert spec is not None and spec.loader is not None
        mod = importlib.util.module_from_spec(spec)
        sys.modules[spec.name] = mod  # dataclasses look their module up there
        spec.loader.exec_module(mod)
        return mod
    return importlib.import_module(source)


def parser_of(source: str) -> argparse.ArgumentParser:
    """The parser ``source``'s ``_main`` builds (stopped at its ``parse_args``)."""
    source, *argv = source.split()
    mod = _load(source)
    real = argparse.ArgumentParser.parse_args

    def grab(self: argparse.ArgumentParser, *a: Any, **k: Any) -> Any:
        raise _Parser(self)

    argparse.ArgumentParser.parse_args = grab  # type: ignore[method-assign,assignment]
    try:
        mod._main(argv)
    except _Parser as got:
        return got.parser
    finally:
        argparse.ArgumentParser.parse_args = real  # type: ignore[method-assign]
    raise RuntimeError(f"{source}: _main returned without parsing its arguments")


def _cell(text: str) -> str:
    return " ".join(text.split()).replace("|", "\\|")


def flags_table(parser: argparse.ArgumentParser) -> str:
    rows = ["| flag | default | meaning |", "|---|---|---|"]
    for a in parser._actions:  # argparse has no public list of its actions
        if isinstance(a, argparse._HelpAction):
            continue
        if isinstance(a.metavar, tuple):
            name = " ".join(a.metavar)
        elif a.metavar:
            name = a.metavar
        elif a.choices and a.option_strings:
            name = "{" + ",".join(map(str, a.choices)) + "}"
        else:
            name = a.dest.upper() if a.option_strings else a.dest
        if isinstance(a.nargs, int) and a.nargs > 1 and not isinstance(a.metavar, tuple):
            name = " ".join([name] * a.nargs)
        if a.nargs in ("*", "+"):
            name += " ..."
        flag = (", ".join(a.option_strings) + ("" if a.nargs == 0 else " " + name)) if a.option_strings else name
        if a.required or (not a.option_strings and a.nargs not in ("?", "*")):
            default = "required"
        elif a.nargs == 0 and a.default in (False, None):
            default = "off"
        elif a.default is None or a.default == argparse.SUPPRESS:
            default = "-"
        else:
            text = " ".join(map(str, a.default)) if isinstance(a.default, list) else str(a.default)
            default = "`" + text.replace(f"{ROOT}/", "") + "`"  # a path in the checkout: relative to it
        help_ = (a.help or "") % {"default": a.default, "prog": parser.prog} if a.help else ""
        rows.append(f"| `{_cell(flag)}` | {default} | {_cell(help_)} |")
    return "\n".join(rows)


def scenarios_table() -> str:
    rows = ["| scenario | what it is |", "|---|---|"]
    for p in sorted(SCENARIOS.glob("*.yaml")):
        data = yaml.safe_load(p.read_text()) or {}
        desc = str(data.get("description") or "").strip().split("\n\n")[0]
        base = f" (starts from `{Path(str(data['base'])).stem}`)" if data.get("base") else ""
        rows.append(f"| `{p.stem}` | {_cell(desc) or '-'}{base} |")
    return "\n".join(rows)


BLOCK = re.compile(r"(<!-- BEGIN (flags: (?P<prog>[^>]+?)|scenarios) -->\n)(.*?)(<!-- END (flags|scenarios) -->)",
                   re.S)


def render(text: str) -> str:
    seen: set[str] = set()

    def fill(m: re.Match[str]) -> str:
        prog = m.group("prog")
        if prog is None:
            body = scenarios_table()
        else:
            if prog not in SOURCES:
                raise SystemExit(f"commands_doc: {DOC.name}: no source for 'flags: {prog}' "
                                 f"(known: {', '.join(SOURCES)})")
            seen.add(prog)
            body = flags_table(parser_of(SOURCES[prog]))
        return f"{m.group(1)}{body}\n{m.group(5)}"

    out = BLOCK.sub(fill, text)
    missing = [p for p in SOURCES if p not in seen]
    if missing:
        raise SystemExit(f"commands_doc: {DOC.name} has no flag table for {', '.join(missing)}")
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="commands_doc", description=__doc__.splitlines()[0])
    ap.add_argument("--check", action="store_true", help="exit 1 if docs/commands.md would change")
    args = ap.parse_args(argv)
    text = DOC.read_text()
    new = render(text)
    if args.check:
        if new != text:
            print(f"commands_doc: {DOC} is stale; run ./scripts/swarm exec python scripts/commands_doc.py",
                  file=sys.stderr)
            return 1
        return 0
    if new != text:
        DOC.write_text(new)
        print(f"commands_doc: rewrote the tables of {DOC}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
