"""What every test folder shares: isolation of parallel workers, scheduling, and strictness.

Parallel workers (``pytest -n N``, pytest-xdist): each worker owns its own block of ROS domain
ids, and each test (or module-scoped stack run) takes a fresh id from that block, so two
workers' processes never discover each other and a test's lingering process never talks into
the next test. Every process a test starts inherits ``ROS_DOMAIN_ID`` / ``SWARM_DOMAIN_ID``
(the runner's domain) and ``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST``. Temporary directories
are per worker already (``tmp_path``); pseudo-terminals are allocated per test.

Scheduling: tests that share a module-scoped fixture (one stack run read by many tests) are one
work unit (an ``xdist_group``), so the run happens once, on one worker. Units run longest first,
so no worker is left with a long test at the end: by the durations of the last run (pytest's
cache), on a fresh clone by those in ``tests/durations.json`` (written by
``./scripts/swarm test --store-durations``), and for a test in neither by its ``slow`` marker.

Strictness: under ``./scripts/swarm test`` (``SWARM_REQUIRE_ROS=1``) a missing rclpy or
swarm_msgs fails the session, and a test or module that skips fails: the README's command runs
every test or says why not.
"""

from __future__ import annotations

import itertools
import json
import os
from collections.abc import Iterator
from pathlib import Path

import pytest

# ROS 2 domain ids 0..232 are valid; 1..224 go to test workers, 225..232 stay free for the
# benchmarks (bench_radio and friends) run beside a test session.
FIRST_DOMAIN, LAST_DOMAIN, DOMAINS_PER_WORKER = 1, 224, 28
CACHE_KEY = "swarm/durations"
DURATIONS_FILE = Path(__file__).resolve().parent / "tests" / "durations.json"


def pytest_addoption(parser: pytest.Parser) -> None:
    parser.addoption("--store-durations", action="store_true",
                     help=f"write this run's test durations to {DURATIONS_FILE.name} (the order of a fresh clone)")


def _worker() -> int:
    name = os.environ.get("PYTEST_XDIST_WORKER", "gw0")
    return int(name[2:]) if name.startswith("gw") and name[2:].isdigit() else 0


class DomainPool:
    """The ROS domain ids of this worker, handed out in turn."""

    def __init__(self, worker: int) -> None:
        first = FIRST_DOMAIN + DOMAINS_PER_WORKER * worker
        last = first + DOMAINS_PER_WORKER - 1
        if last > LAST_DOMAIN:
            n_max = (LAST_DOMAIN - FIRST_DOMAIN + 1) // DOMAINS_PER_WORKER
            raise pytest.UsageError(f"-n: at most {n_max} test workers (ROS domain ids {FIRST_DOMAIN}..{LAST_DOMAIN}"
                                    f" in blocks of {DOMAINS_PER_WORKER}); worker {worker} has none left")
        self.first, self.last = first, last
        self._ids: Iterator[int] = itertools.cycle(range(first, last + 1))

    def take(self) -> int:
        return next(self._ids)


_POOL: DomainPool | None = None


def _strict() -> bool:
    return os.environ.get("SWARM_REQUIRE_ROS", "") not in ("", "0")


def pytest_configure(config: pytest.Config) -> None:
    global _POOL
    _POOL = DomainPool(_worker())
    os.environ["ROS_DOMAIN_ID"] = os.environ["SWARM_DOMAIN_ID"] = str(_POOL.first)
    os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    if _strict():
        missing = []
        for mod in ("rclpy", "swarm_msgs.msg"):
            try:
                __import__(mod)
            except ImportError as e:
                missing.append(f"{mod} ({e})")
        if missing:
            raise pytest.UsageError(
                "SWARM_REQUIRE_ROS is set but " + ", ".join(missing) + " cannot be imported: run the tests with"
                " ./scripts/swarm test (it sets up the venv and builds ros2_ws), or unset SWARM_REQUIRE_ROS to"
                " let the ROS tests skip")


@pytest.fixture(scope="session")
def ros_domains() -> DomainPool:
    """For module-scoped fixtures: ``ros_domains.take()`` is a fresh domain id of this worker."""
    assert _POOL is not None
    return _POOL


@pytest.fixture(autouse=True)
def ros_domain(ros_domains: DomainPool, monkeypatch: pytest.MonkeyPatch) -> int:
    """A fresh ROS domain id for this test, also in ``ROS_DOMAIN_ID`` and ``SWARM_DOMAIN_ID`` (the
    runner's), so ``rclpy.init()`` and every process the test starts join it."""
    d = ros_domains.take()
    monkeypatch.setenv("ROS_DOMAIN_ID", str(d))
    monkeypatch.setenv("SWARM_DOMAIN_ID", str(d))
    return d


# ---------------------------------------------------------------------------------- scheduling


# session-scoped fixtures that are one stack run read by tests of several modules (tests/conftest.py)
SHARED_RUNS = ("e2e_run",)


def _shared_fixture_group(item: pytest.Item) -> str | None:
    """The shared run this test reads: a session-scoped one of ``SHARED_RUNS``, or the module whose
    module- (or package-) scoped fixture it uses; None if neither."""
    info = getattr(item, "_fixtureinfo", None)
    if info is None:
        return None
    for name in SHARED_RUNS:
        if name in info.names_closure:
            return f"shared run {name}"
    for name in info.names_closure:
        defs = info.name2fixturedefs.get(name)
        if defs and defs[-1].scope in ("module", "package", "class"):
            return item.nodeid.split("::")[0]
    return None


def _unit(item: pytest.Item) -> str:
    for m in item.iter_markers("xdist_group"):
        return str(m.kwargs.get("name", m.args[0] if m.args else "default"))
    return item.nodeid


def _cost(item: pytest.Item, durations: dict[str, float]) -> float:
    if item.nodeid in durations:  # seconds in the last run
        return durations[item.nodeid]
    return 10.0 if item.get_closest_marker("slow") else 0.5


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    for item in items:
        group = _shared_fixture_group(item)
        if group is not None and not any(True for _ in item.iter_markers("xdist_group")):
            item.add_marker(pytest.mark.xdist_group(name=group))
    cache = getattr(config, "cache", None)
    durations: dict[str, float] = cache.get(CACHE_KEY, {}) if cache is not None else {}
    if not durations and DURATIONS_FILE.exists():
        durations = json.loads(DURATIONS_FILE.read_text())
    cost: dict[str, float] = {}
    for item in items:
        unit = _unit(item)
        cost[unit] = cost.get(unit, 0.0) + _cost(item, durations)
    if not durations:  # a shared stack run (a module's fixture, 20-60 s) first, then the slow ones
        for unit in {_unit(item) for item in items if _unit(item) != item.nodeid}:
            cost[unit] += 60.0
    first = {}
    for i, item in enumerate(items):
        first.setdefault(_unit(item), i)
    # stable: longest unit first; inside a unit, the collection order (fixtures rely on it)
    items.sort(key=lambda it: (-cost[_unit(it)], first[_unit(it)]))


_DURATIONS: dict[str, float] = {}


def pytest_runtest_logreport(report: pytest.TestReport) -> None:
    # on the controller (and without xdist), every phase of every test comes through here
    _DURATIONS[report.nodeid] = _DURATIONS.get(report.nodeid, 0.0) + report.duration


def pytest_sessionfinish(session: pytest.Session) -> None:
    cache = getattr(session.config, "cache", None)  # None under -p no:cacheprovider
    if os.environ.get("PYTEST_XDIST_WORKER") or cache is None or not _DURATIONS:
        return
    if session.config.option.collectonly or getattr(session.config.option, "keyword", "") or \
            getattr(session.config.option, "markexpr", ""):
        return
    known: dict[str, float] = cache.get(CACHE_KEY, {})
    known.update({k: round(v, 3) for k, v in _DURATIONS.items()})
    cache.set(CACHE_KEY, known)
    if session.config.getoption("store_durations"):
        # the tests of a second or more: the rest count as half a second either way
        long = {k: round(v, 1) for k, v in sorted(_DURATIONS.items()) if v >= 1.0}
        DURATIONS_FILE.write_text(json.dumps(long, indent=0) + "\n")


# ---------------------------------------------------------------------------------- strictness


@pytest.hookimpl(hookwrapper=True)
def pytest_runtest_makereport(item: pytest.Item, call: pytest.CallInfo[None]):  # type: ignore[no-untyped-def]
    outcome = yield
    report = outcome.get_result()
    if _strict() and report.skipped and not hasattr(report, "wasxfail"):
        reason = report.longrepr[2] if isinstance(report.longrepr, tuple) else str(report.longrepr)
        report.outcome = "failed"
        report.longrepr = f"skipped under SWARM_REQUIRE_ROS (./scripts/swarm test runs every test): {reason}"


@pytest.hookimpl(hookwrapper=True)
def pytest_make_collect_report(collector: pytest.Collector):  # type: ignore[no-untyped-def]
    outcome = yield
    report = outcome.get_result()
    if _strict() and report.skipped:
        reason = report.longrepr[2] if isinstance(report.longrepr, tuple) else str(report.longrepr)
        report.outcome = "failed"
        report.longrepr = f"module skipped under SWARM_REQUIRE_ROS (./scripts/swarm test runs every test): {reason}"


@pytest.fixture
def ros_ctx(ros_domain: int) -> Iterator[int]:
    """rclpy initialised in this test's domain (``ros_domain``) and shut down after it."""
    import rclpy

    rclpy.init(domain_id=ros_domain)
    yield ros_domain
    rclpy.try_shutdown()
