"""The law's rules for large robots and real conditions: slide_below (a robot stalled at the bound
slides), own_memory (a robot reads its own last h_i and vacancy report from memory, not from its late
broadcast), hop_age (late hop counts age) and spare_targets (with m > n the deepest targets stay free)."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
from scipy.spatial import cKDTree

from swarm_bullet.controllers import meanshift as ms
from swarm_bullet.controllers import meanshift_vacancy as vac
from swarm_bullet.controllers.base import Sensed
from swarm_bullet.controllers.cohesion import target_depths, target_graph
from swarm_bullet.controllers.meanshift_spares import law_targets
from swarm_bullet.controllers.meanshift_tables import NeighbourPairs
from swarm_bullet.controllers.safety import bound_velocity, neighbour_pairs
from swarm_bullet.metrics import connected_parts


def _bound(v, P, slide_below, dt=0.1, r_body=0.15):
    ni, nj, nd = neighbour_pairs(P, 1.7)
    return bound_velocity(np.array(v, float), P, ni, nj, nd, dt, r_body, 2.0, rule="pairwise", margin=0.95,
                          slide_below=slide_below)


def test_a_robot_stalled_at_the_bound_slides_and_a_free_one_is_scaled_as_before():
    P = np.array([[0.0, 0.0], [0.3, 0.0], [5.0, 5.0], [5.4, 5.0]])
    # robot 0 at the bound of 1, half its command into 1: "pairwise" stops it dead, slide_below lets it slide;
    # robot 2 is 0.4 m from 3 and closes on it: scaled by 0.2375 (> 0.05), as the pairwise bound does
    v = [[1.0, 1.0], [0.0, 0.0], [2.0, 0.0], [0.0, 0.0]]
    off, on = _bound(v, P, 0.0), _bound(v, P, 0.05)
    assert np.linalg.norm(off[0]) == pytest.approx(0.0)
    np.testing.assert_allclose(on[0], [0.0, 1.0], atol=1e-12)
    np.testing.assert_allclose(on[2:], off[2:])
    assert on[2, 0] == pytest.approx(0.95 * (0.4 - 0.3) / 2 / 0.1)


def test_slide_below_keeps_the_pairwise_guarantee():
    rng = np.random.default_rng(5)
    for _ in range(40):
        P = rng.uniform(0, 1.5, (12, 2))
        P = P[[i for i in range(12) if all(np.linalg.norm(P[i] - P[j]) > 0.31 for j in range(i))]]
        v = rng.normal(0, 3, (len(P), 2))
        out = _bound(v, P, 0.3)
        gap = P[None, :, :] - P[:, None, :]                                  # p_j - p_i
        d = np.linalg.norm(gap, axis=2) + np.eye(len(P))
        closing = np.einsum("ik,ijk->ij", out, gap) / d
        allowed = 0.95 * (d - 0.3) / 2 / 0.1
        assert (closing[~np.eye(len(P), dtype=bool)] <= allowed[~np.eye(len(P), dtype=bool)] + 1e-9).all()
        assert (np.linalg.norm(out, axis=1) <= 2.0 + 1e-9).all()


def _pairs(i, j, P):
    i, j = np.asarray(i, dtype=np.int64), np.asarray(j, dtype=np.int64)
    o = (P[i] - P[j]) @ np.array([1.0, 1j])
    return NeighbourPairs(i, j, np.abs(o), o)


def test_own_memory_keeps_a_robots_fresh_report_when_its_broadcast_is_late():
    """Robot 0 hears nobody; its broadcast as delivered (3 cycles late) holds no report, its memory holds
    the vacancy it saw itself last cycle: with own_memory it keeps that report (one hop older)."""
    P = np.array([[0.0, 0.0], [9.0, 0.0]])
    Q = np.array([[20.0, 20.0]])
    p = ms.MeanShiftParams()
    state = ms.init(2, Q, p, np.random.default_rng(0))
    own = vac.VacancyReports(np.array([0, 2]), np.array([[3.0, 0.0], [np.nan, np.nan]]), np.array([4.0, -np.inf]),
                             np.array([3.0 + 0j, complex(np.nan, np.nan)]))
    live = ms.live_pairs(P, Q, np.zeros(0, int), np.zeros(0, int), np.zeros(0), np.zeros(0), 2, p)
    heard = _pairs([], [], P)
    with_memory = vac.vacancy_relay(P, Q, live, np.zeros(0), state, heard, 4.5, 2, p, own)
    assert with_memory.hop[0] == 1 and np.allclose(with_memory.at[0], [3.0, 0.0]) and with_memory.stamp[0] == 4.0
    from_broadcast = vac.vacancy_relay(P, Q, live, np.zeros(0), state, heard, 4.5, 2, p)
    assert from_broadcast.hop[0] == 2 and not np.isfinite(from_broadcast.at[0]).any()


def test_freshest_relay_ranks_a_robots_memory_as_itself():
    rng = np.random.default_rng(2)
    n = 6
    for _ in range(30):
        pairs = np.unique(rng.integers(0, n, (25, 2)), axis=0)
        ci, cj = pairs[pairs[:, 0] != pairs[:, 1]].T
        hop, stamp = rng.integers(0, 4, n), rng.integers(0, 3, n).astype(float)
        # the memory as an extra pair (i, i) of a plain candidate list, and as `own`
        plain = vac.freshest_relay(np.r_[ci, np.arange(n)], np.r_[cj, np.arange(n)], n, hop, stamp)
        private = vac.freshest_relay(ci, cj, n, hop, stamp, own=(hop, stamp))
        np.testing.assert_array_equal(np.where(private >= n, private - n, private), plain)
        assert ((private >= n) == ((plain == np.arange(n)) & (plain >= 0))).all()


def test_own_memory_and_hop_age_change_nothing_without_faults():
    """Every broadcast one cycle old and none lost: the private copies equal the broadcasts and no hop
    count is aged, so the runs are the same step by step."""
    Q = np.array([[x, y] for x in range(4) for y in range(3)], float)
    P0 = np.random.default_rng(1).uniform(-3, 6, (12, 2))
    P0 = P0[[i for i in range(12) if all(np.linalg.norm(P0[i] - P0[j]) > 0.35 for j in range(i))]]
    Q = Q[:len(P0)]
    paths = []
    for p in (ms.MeanShiftParams(hop_age=True), ms.MeanShiftParams(own_memory=False, hop_age=False)):
        P, rng = P0.copy(), np.random.default_rng(0)
        state = ms.init(len(P), Q, p, rng)
        for k in range(60):
            v, state = ms.step(Sensed(P, Q, 0.1, 0.1 * k), state, p, rng)
            P = P + 0.1 * v
        paths.append(P)
    np.testing.assert_array_equal(paths[0], paths[1])


def test_hop_age_adds_the_cycles_a_broadcast_is_late():
    P = np.array([[0.0, 0.0], [1.0, 0.0], [2.0, 0.0]])
    heard = _pairs([0, 1, 1, 2], [1, 0, 2, 1], P)
    stamp = np.array([0.5, 0.2, 0.6])                                       # at t = 0.7: 2, 5, 1 cycles old
    p = ms.MeanShiftParams(hop_age=True)
    aged = ms.aged_by(stamp, heard, Sensed(P, P, 0.1, 0.7), p)
    np.testing.assert_array_equal(aged, [4, 1, 0, 4])                      # (0 hears 1: 5 cycles) ...
    h = np.array([3, 0, 1])
    h_j, _, h_i = ms.hop_counts(heard, h, 10, p, aged)
    np.testing.assert_array_equal(h_j, [4, 4, 1, 4])
    np.testing.assert_array_equal(h_i[:3], [5, 2, 5])
    assert ms.aged_by(np.full(3, 0.6), heard, Sensed(P, P, 0.1, 0.7), p) is None       # one cycle old: as (7)
    assert ms.aged_by(stamp, heard, Sensed(P, P, 0.1, 0.7), replace(p, hop_age=False)) is None


def test_spare_targets_leave_the_deepest_free_and_the_rest_connected():
    # a comb: a spine of 10 targets with a tooth of 3 below every other one
    Q = np.array([[x, 0.0] for x in range(10)] + [[x, -y] for x in range(0, 10, 2) for y in (1, 2, 3)], float)
    depth = target_depths(target_graph(Q, 1.0))
    for n in (5, 12, 20, 24):
        keep = law_targets(Q, n, 1.0)
        assert len(keep) == n and connected_parts(Q[keep], 1.0) == 1
        dropped = np.setdiff1d(np.arange(len(Q)), keep)
        assert depth[dropped].min() >= depth[keep].max()                   # only the deepest go
    assert len(law_targets(Q, 12, 1.0, spare=4)) == len(Q) - 4
    np.testing.assert_array_equal(law_targets(Q, 30, 1.0), np.arange(len(Q)))   # m <= n: every target


def test_spare_targets_shrink_the_laws_target_set_and_literal_keeps_q():
    Q = np.array([[x, 0.0] for x in range(12)], float)
    state = ms.init(8, Q, ms.MeanShiftParams(), np.random.default_rng(0))   # 4 spares, 0.75 of them left out
    assert len(state.target_tree.data) == 9 and state.spacing == pytest.approx(1.0)
    kept = np.sort(state.target_tree.data[:, 0])
    np.testing.assert_array_equal(kept, np.arange(9) + (1 if kept[0] > 0 else 0))   # a contiguous run
    P = np.c_[np.linspace(0, 11, 8), np.full(8, 2.0)]
    v, _ = ms.step(Sensed(P, Q, 0.1, 0.0), state, ms.MeanShiftParams(), np.random.default_rng(0))
    assert v.shape == (8, 2) and np.isfinite(v).all()
    assert len(ms.init(8, Q, ms.MeanShiftParams(variant="literal"), np.random.default_rng(0)).target_tree.data) == 12


def test_literal_turns_the_large_robot_and_real_condition_rules_off():
    r = ms.MeanShiftParams(variant="literal").resolved()
    assert (r.slide_below, r.own_memory, r.hop_age, r.spare_targets) == (0.0, False, False, 0.0)
    state = ms.init(3, np.eye(3, 2), ms.MeanShiftParams(variant="literal"), np.random.default_rng(0))
    assert state.own_hop is None and state.hop_stamp is None
    assert tuple(cKDTree(np.eye(3, 2)).data.shape) == state.target_tree.data.shape


def test_spare_targets_close_the_gap_robots_on_both_ends_of_a_line_leave():
    """9 targets in a line, 6 robots on both ends with the centre free: the law alone leaves the held
    targets in two pieces; with spare_targets = 1 (every spare target left out) they end in one. (The
    default 0.75 keeps one spare of the 3 in the law's set, and on a line any free inner target cuts.)"""
    line = np.c_[np.arange(9.0), np.zeros(9)]
    parts = {}
    for spare in (0.0, 1.0):
        p = ms.MeanShiftParams(spare_targets=spare)
        P, rng = line[[0, 1, 2, 6, 7, 8]].copy(), np.random.default_rng(1)
        state = ms.init(len(P), line, p, rng)
        for k in range(150):
            v, state = ms.step(Sensed(P, line, 0.1, 0.1 * k), state, p, rng)
            P = P + 0.1 * v
        d = np.linalg.norm(P[:, None] - line[None], axis=2)
        assert (d.min(axis=1) < 0.05).all()
        parts[spare] = connected_parts(line[d.argmin(axis=1)], 1.0)
    assert parts == {0.0: 2, 1.0: 1}
