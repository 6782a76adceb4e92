"""The edge ledger: the P / PI estimators under asynchronous, lossy, delayed exchange.

An event-driven network of agents, each stepping on its own clock from the last packet it
holds of every neighbour, packets lost at random and delivered late. The reference is the
exact average of the inputs (numpy), not the estimator itself.
"""

from __future__ import annotations

import heapq

import numpy as np
import pytest

from swarm_agent_pkg.core.estimators import ConsensusEstimator, simulate_network
from swarm_common.validate import CoreValueError


def run_async(est: ConsensusEstimator, r: np.ndarray, *, ledger: bool, t_end: float, seed: int,
              loss: float = 0.2, latency: float = 0.03, a0: float = 0.5, b0: float = 0.1,
              leaves: dict[int, float] | None = None) -> tuple[list, list[bool]]:
    """Agents on a complete graph step at their own periods (0.08-0.12 s) and broadcast each step."""
    rng = np.random.default_rng(seed)
    n = r.shape[0]
    leaves = leaves or {}
    period = rng.uniform(0.08, 0.12, n)
    states = [est.init(r[i]) for i in range(n)]
    held: list[dict[int, tuple[np.ndarray, np.ndarray]]] = [{} for _ in range(n)]  # j -> (msg, entry for i)
    last = np.zeros(n)
    events: list[tuple[float, int, str, int, object]] = [(rng.uniform(0, 0.1), i, "step", i, None) for i in range(n)]
    heapq.heapify(events)
    alive = [True] * n
    while events:
        t, _, kind, i, payload = heapq.heappop(events)
        if t > t_end:
            break
        for j, t_leave in leaves.items():
            if alive[j] and t >= t_leave:
                alive[j] = False
                for h in held:
                    h.pop(j, None)  # the neighbours drop it (timeout) and keep their ledger entry
        if not alive[i]:
            continue
        if kind == "rx":
            sender, msg, entry, _stamp = payload  # type: ignore[misc]
            if not alive[sender]:
                continue
            held[i][sender] = (msg, entry)
            if ledger:
                states[i] = est.reconcile(states[i], sender, entry)
            continue
        ids = sorted(held[i])
        msgs = np.array([held[i][j][0] for j in ids]).reshape(len(ids), est.message_size)
        w = np.full(len(ids), 1.0)
        states[i] = est.step(states[i], r[i], msgs, a0 * w, t - last[i] if last[i] else period[i],
                             b=b0 * w if est.kind == "PI" else None, neighbor_ids=ids if ledger else None)
        last[i] = t
        msg = est.message(states[i], r[i])
        for j in range(n):
            if j != i and rng.random() >= loss:
                entry = est.ledger_entries(states[i], [j])[0]
                heapq.heappush(events, (t + latency * rng.uniform(0.5, 1.5), j, "rx", j, (i, msg, entry, t)))
        heapq.heappush(events, (t + period[i], i, "step", i, None))
    return states, alive


def outputs(est, states, r, alive):
    return np.array([est.output(s, r[i]) for i, s in enumerate(states) if alive[i]])


R = np.random.default_rng(7).normal(size=(6, 3)) * [1.0, 2.0, 5.0]


def test_p_gamma0_async_without_ledger_is_biased_and_with_it_is_exact():
    est = ConsensusEstimator("P", 0.0, 3)
    alive = [True] * 6
    plain, _ = run_async(est, R, ledger=False, t_end=60.0, seed=1)
    fixed, _ = run_async(est, R, ledger=True, t_end=60.0, seed=1)
    mean = R.mean(axis=0)
    err_plain = np.abs(outputs(est, plain, R, alive) - mean).max()
    err_fixed = np.abs(outputs(est, fixed, R, alive) - mean).max()
    assert err_plain > 1e-2  # asynchronous fluxes do not cancel: sum(w) drifts for good
    assert err_fixed < 1e-6 * np.abs(R).max()


def test_pi_async_with_ledger_reaches_the_exact_average():
    est = ConsensusEstimator("PI", 0.2, 3)
    states, alive = run_async(est, R, ledger=True, t_end=150.0, seed=2)
    np.testing.assert_allclose(outputs(est, states, R, alive), np.broadcast_to(R.mean(axis=0), (6, 3)),
                               atol=1e-4)


def test_p_gamma0_keeps_the_closed_form_offset_after_an_agent_leaves():
    """Fig 5.2: the leaver takes its w with it; survivors agree on mean(r_rest) - w_left / (n - 1)."""
    est = ConsensusEstimator("P", 0.0, 3)
    states, alive = run_async(est, R, ledger=True, t_end=80.0, seed=3, leaves={5: 40.0})
    y = outputs(est, states, R, alive)
    # the leaver's w at the time it left: run the same schedule up to then
    before, _ = run_async(est, R, ledger=True, t_end=40.0, seed=3)
    w_left = before[5].w
    expect = R[:5].mean(axis=0) - w_left / 5.0
    assert np.abs(w_left).max() > 0.1  # a real offset, not zero
    np.testing.assert_allclose(y, np.broadcast_to(expect, y.shape), atol=2e-3 * np.abs(R).max())


@pytest.mark.parametrize("kind,gamma", [("P", 0.0), ("P", 0.5), ("PI", 0.5)])
def test_reconciling_a_synchronous_lossless_exchange_changes_nothing(kind, gamma):
    """In lock step the two ends already agree (L_ij = -L_ji): the ledger is the plain estimator."""
    est = ConsensusEstimator(kind, gamma, 2)
    rng = np.random.default_rng(5)
    n, dt = 4, 0.1
    r = rng.normal(size=(n, 2))
    a = np.ones((n, n)) - np.eye(n)
    ref = simulate_network(est, n=n, inputs=lambda t: r, a_weights=lambda t: 0.8 * a,
                           b_weights=(lambda t: 0.2 * a) if kind == "PI" else None, dt=dt, t_end=3.0)
    states = [est.init(r[i]) for i in range(n)]
    for _ in range(30):
        msgs = [est.message(s, r[i]) for i, s in enumerate(states)]
        new = []
        for i in range(n):
            ids = [j for j in range(n) if j != i]
            m = np.array([msgs[j] for j in ids])
            new.append(est.step(states[i], r[i], m, np.full(n - 1, 0.8), dt,
                                b=np.full(n - 1, 0.2) if kind == "PI" else None, neighbor_ids=ids))
        entries = [{j: est.ledger_entries(new[i], [j])[0] for j in range(n) if j != i} for i in range(n)]
        for i in range(n):
            for j in range(n):
                if j != i:
                    np.testing.assert_allclose(entries[i][j], -entries[j][i], atol=1e-12)
                    new[i] = est.reconcile(new[i], j, entries[j][i])
        states = new
    y = np.array([est.output(s, r[i]) for i, s in enumerate(states)])
    np.testing.assert_allclose(y, ref.y[-1], atol=1e-10)


def test_reconcile_keeps_the_own_part_and_halves_the_disagreement():
    est = ConsensusEstimator("PI", 0.3, 2)
    s0 = est.init(np.array([1.0, 2.0]))
    s1 = est.step(s0, [1.0, 2.0], np.array([[0.0, 0.0, 0.5, 0.5]]), [1.0], 0.1, b=[0.5], neighbor_ids=[4])
    mine = est.ledger_entries(s1, [4])[0]
    theirs = -mine + np.array([0.2, -0.1, 0.05, 0.0])  # their view differs by a mismatch
    s2 = est.reconcile(s1, 4, theirs)
    own = lambda s: np.concatenate([s.v, s.w]) + sum(s.ledger.values())  # noqa: E731
    np.testing.assert_allclose(own(s2), own(s1), atol=1e-12)
    np.testing.assert_allclose(est.ledger_entries(s2, [4])[0] + theirs, 0.5 * (mine + theirs), atol=1e-12)
    assert np.all(est.ledger_entries(s2, [99]) == 0.0)


def test_ledger_arguments_are_checked():
    est = ConsensusEstimator("P", 0.0, 2)
    s = est.init(np.zeros(2))
    with pytest.raises(CoreValueError, match="neighbor_ids"):
        est.step(s, [0, 0], np.zeros((2, 2)), [1.0, 1.0], 0.1, neighbor_ids=[3, 3])
    with pytest.raises(CoreValueError, match="neighbor_ids"):
        est.step(s, [0, 0], np.zeros((2, 2)), [1.0, 1.0], 0.1, neighbor_ids=[0.5, 1.5])
    with pytest.raises(CoreValueError, match="their_entry"):
        est.reconcile(s, 1, [np.nan, 0.0])
    with pytest.raises(CoreValueError, match="their_entry"):
        est.reconcile(s, 1, [0.0, 0.0, 0.0])
