"""hop_sequence (meanshift_sequence.py): hop counts carry their blocked source's time stamp; a vanished
source's field is dropped after the stamp stalls, instead of counting up."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from swarm_bullet.controllers import meanshift as ms
from swarm_bullet.controllers.base import Sensed
from swarm_bullet.controllers.meanshift_sequence import sequence_init, sequence_update, with_given_up
from swarm_bullet.controllers.meanshift_tables import NeighbourPairs
from swarm_bullet.errors import InputError
from swarm_bullet.faults import parse_faults
from swarm_bullet.faults_injector import FaultInjector

DT = 0.1


def _chain(n: int) -> NeighbourPairs:
    """Robots 0 .. n - 1 on a line, each hearing its two neighbours."""
    i = np.r_[np.arange(n - 1), np.arange(1, n)]
    j = np.r_[np.arange(1, n), np.arange(n - 1)]
    return NeighbourPairs(i, j, np.ones(len(i)), np.ones(len(i), complex))


def _relay(n, blocked_until, cycles, stall_limit, latency=0, second_source=None):
    """Eq. (7) along a chain with robot 0 blocked until cycle `blocked_until` (and `second_source` blocked
    throughout), every broadcast `latency` cycles late; the hop counts per cycle."""
    pairs, p = _chain(n), ms.MeanShiftParams(hop_sequence=stall_limit)
    state = ms.MeanShiftState(hop_count=np.full(n, n), vacancy_hop=None, vacancy_at=None, vacancy_stamp=None,
                              escaping=None, capturing=None, shifting=None, target_tree=None,
                              hop_stamp=np.full(n, -np.inf), **sequence_init(n))
    sent, rows = [state] * (latency + 1), []
    for c in range(cycles):
        heard = replace(state, hop_count=sent[0].hop_count, source_stamp=sent[0].source_stamp,
                        source_id=sent[0].source_id, hop_stamp=sent[0].hop_stamp)
        aged = with_given_up(None, pairs, heard, n) if stall_limit else None
        h_j, h_min, h_common = ms.hop_counts(pairs, heard.hop_count, n, p, aged)
        blocked = np.zeros(n, bool)
        blocked[0] = c < blocked_until
        if second_source is not None:
            blocked[second_source] = True
        h_new = np.where(blocked, 0, h_common).astype(np.int64)
        extra = {}
        if stall_limit:
            h_new, extra = sequence_update(h_new, np.ones(n, bool), pairs, h_j, h_min, heard, c * DT, DT, n,
                                           stall_limit)
        state = replace(state, hop_count=h_new, hop_stamp=np.full(n, c * DT), **extra)
        sent = sent[1:] + [state]
        rows.append(h_new)
    return np.array(rows)


@pytest.mark.parametrize("latency", [0, 3])
def test_a_live_source_keeps_its_field_however_late_the_relay(latency):
    rows = _relay(8, 10**6, 120, stall_limit=4, latency=latency)
    np.testing.assert_array_equal(rows[-1], np.arange(8))               # h = hops to robot 0, never dropped
    assert (rows[60:] == np.arange(8)).all()


def test_a_vanished_sources_field_is_dropped_instead_of_counted_up_when_the_relay_is_late():
    n, gone, latency = 40, 60, 3                                        # a field counts up to n = 40
    off = _relay(n, gone, 200, stall_limit=0, latency=latency)
    on = _relay(n, gone, 200, stall_limit=4, latency=latency)
    late = gone + 6 + 8 * (latency + 1)                                 # the stall, then 8 relays
    near = slice(0, 6)
    assert (off[late, near] < n).all() and (off[late, near] > np.arange(6)).all()   # without it: counting up
    assert (on[late:, near] == n).all()                                 # with it: no source, so no gradient
    # with one-cycle-old broadcasts nobody hears late: the field counts up as without the rule
    np.testing.assert_array_equal(_relay(n, gone, 200, stall_limit=4), _relay(n, gone, 200, stall_limit=0))


def test_after_a_vanished_source_the_chain_waits_for_the_live_one_without_a_phantom_gradient():
    n = 10
    off = _relay(n, 40, 160, stall_limit=0, latency=3, second_source=n - 1)
    on = _relay(n, 40, 160, stall_limit=4, latency=3, second_source=n - 1)
    live = np.arange(n - 1, -1, -1)                                     # h = hops to robot n - 1
    np.testing.assert_array_equal(on[-1], live)
    settled = lambda rows: np.flatnonzero(~(rows == live).all(axis=1)).max() + 1   # noqa: E731
    assert settled(on) <= settled(off)
    # robot 0 (the vanished source) counts up 2, 4, 6, 8 without the rule; with it, it reads "no source" (n)
    # until the live field arrives: no gradient (8) toward a robot that is no longer blocked
    assert {4, 6, 8} <= set(off[40:, 0].tolist())
    assert set(on[40 + 4 + 2 * 4:, 0].tolist()) <= {n, n - 1}
    pairs = _chain(3)
    # the vanished source's given-up stamps do not hide newer ones: robot 0 blocks again and is heard
    state = ms.MeanShiftState(hop_count=np.array([0, 1, 2]), vacancy_hop=None, vacancy_at=None, vacancy_stamp=None,
                              escaping=None, capturing=None, shifting=None, target_tree=None, **sequence_init(3))
    state = replace(state, source_stamp=np.array([5.0, 4.9, 4.8]), source_id=np.array([0, 0, 0]))
    state.source_memory[1, 3:] = (4.9, 0)                               # robot 1 gave up robot 0 at stamp 4.9
    # pairs (0, 1), (1, 2), (1, 0), (2, 1): robot 1 ignores robot 2's old stamp, hears robot 0's newer one
    assert with_given_up(None, pairs, state, 3).tolist() == [0, 3, 0, 0]
    state = replace(state, source_stamp=np.array([4.9, 4.9, 4.8]))
    assert with_given_up(None, pairs, state, 3).tolist() == [0, 3, 3, 0]   # no newer stamp: both read h_j = n


def test_the_stamps_are_broadcasts_the_fault_layer_delays_and_off_changes_nothing():
    assert {"source_stamp", "source_id"} <= set(ms.SPEC.broadcast_fields)
    with pytest.raises(InputError, match="hop_sequence"):
        ms.MeanShiftParams(hop_sequence=-1)
    assert ms.MeanShiftParams(hop_sequence=8, variant="literal").resolved().hop_sequence == 0
    Q = np.array([[x, 0.0] for x in range(5)], float)
    P = np.r_[Q, [[2.0, 1.0]]]                                          # robot 5 sees only taken targets: blocked
    rng = np.random.default_rng(0)
    assert ms.init(6, Q, ms.MeanShiftParams(), rng).source_memory is None
    p = ms.MeanShiftParams(hop_sequence=8)
    state = ms.init(6, Q, p, rng)
    inj = FaultInjector(parse_faults({"latency": 0.3}, 6, "test"), 6, 0, DT, ms.SPEC, "test", "meanshift")
    for c in range(6):
        heard = inj.heard(state)
        _, state = ms.step(Sensed(P, Q, DT, c * DT), heard, p, rng)
    assert state.hop_count[5] == 0 and state.source_id[5] == 5
    assert state.source_stamp[5] == pytest.approx(5 * DT)              # the blocked robot stamps itself now
    # what the others acted on at cycle 5 was broadcast 3 cycles late: robot 5's stamp of cycle 1
    assert np.nanmax(np.where(np.isfinite(heard.source_stamp), heard.source_stamp, np.nan)) == pytest.approx(DT)
    assert set(heard.source_id[:5]) <= {5, -1} and (state.source_id[:5] == 5).any()


def test_with_one_cycle_old_broadcasts_nothing_changes_though_sources_vanish(monkeypatch):
    """Fault-free (every broadcast one cycle old) nobody hears late, so no source is dropped and the run is the
    same step by step as without the field; with the lateness test bypassed the same run does change (sources
    vanish in it, and their fields would be dropped)."""
    from swarm_bullet.controllers import meanshift_sequence as seq
    from swarm_bullet.placement import start_positions
    from swarm_bullet.shapes import make_shape

    Q = make_shape("star", 30, 1.0).targets
    P0, _ = start_positions(Q, 30, 0, "around")

    def run(p):
        P, rng = P0.copy(), np.random.default_rng(0)
        state = ms.init(30, Q, p, rng)
        for k in range(80):
            v, state = ms.step(Sensed(P, Q, DT, DT * k), state, p, rng)
            P = P + DT * v
        return P

    off, on = run(ms.MeanShiftParams()), run(ms.MeanShiftParams(hop_sequence=2))
    np.testing.assert_array_equal(off, on)
    monkeypatch.setattr(seq, "hears_late", lambda pairs, stamp, t, dt, n: np.ones(n, bool))
    assert not np.array_equal(off, run(ms.MeanShiftParams(hop_sequence=2)))
