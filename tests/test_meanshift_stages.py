"""Each stage of meanshift.step on its own: hop counts (7), live pairs, weights (9)-(10), (15), the
mean shift (14), capture and shift, guidance (12)-(13), the vacancy relay, escape and yielding."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.spatial import cKDTree

from swarm_bullet.controllers import meanshift as ms
from swarm_bullet.controllers.meanshift_tables import Moves
from swarm_bullet.controllers import meanshift_density as dens
from swarm_bullet.controllers import meanshift_vacancy as vac


def _sensed(P, Q, params):
    P, Q = np.asarray(P, float), np.asarray(Q, float)
    nb, ri, tk, td, _ = ms.sense(P, cKDTree(Q), params)
    return P, Q, nb, ri, tk, td


def test_sense_finds_neighbours_and_targets_within_r_s():
    p = ms.MeanShiftParams()
    P, Q, nb, ri, tk, td = _sensed([[0, 0], [1.0, 0], [5.0, 0]], [[0, 1.0], [3.5, 0]], p)
    assert sorted(zip(nb.i.tolist(), nb.j.tolist())) == [(0, 1), (1, 0)]   # robot 2 is 4 m away from robot 1
    assert np.allclose(nb.offset, (P[nb.i] - P[nb.j]) @ [1, 1j]) and np.allclose(nb.dist, 1.0)
    entries = sorted(zip(ri.tolist(), tk.tolist()))
    assert entries == [(0, 0), (1, 0), (2, 1)]                             # within r_s = 1.7 only
    assert np.allclose(td, np.linalg.norm(P[ri] - Q[tk], axis=1))


def test_hop_counts_eq7_min_of_heard_plus_one_capped_at_n():
    p = ms.MeanShiftParams()
    P = np.array([[0.0, 0], [1.0, 0], [2.0, 0], [9.0, 0]])                # a chain 0-1-2 and a loner
    _, _, nb, *_ = _sensed(P, [[0.0, 0.0]], p)
    h_prev = np.array([0, 4, 4, 1])
    h_j, h_min, h_common = ms.hop_counts(ms.heard_pairs(nb), h_prev, 4, p)
    assert np.array_equal(h_j, h_prev[nb.j])
    assert h_min.tolist() == [4, 0, 4, math.inf]
    assert h_common.tolist() == [4, 1, 4, 4]                               # 5 capped at n = 4; no neighbour: n
    literal = ms.MeanShiftParams(variant="literal").resolved()             # N_i holds i: robot 0 sees its own 0
    assert ms.hop_counts(nb, h_prev, 4, literal)[2].tolist() == [1, 1, 4, 2]


def test_live_pairs_keep_positive_plain_weights_sorted_by_robot_then_distance():
    p = ms.MeanShiftParams()
    rng = np.random.default_rng(3)
    Q = np.c_[np.repeat(np.arange(5.0), 5), np.tile(np.arange(5.0), 5)]
    P = Q[rng.choice(25, 18, replace=False)] + rng.normal(0, 0.2, (18, 2))
    P, Q, _nb, ri, tk, td = _sensed(P, Q, p)
    density, _ = dens.local_density(P, ri, tk, td, len(P), p, with_occupancy=False)
    live = dens.live_pairs(P, Q, ri, tk, td, density, len(P), p)
    plain = dens.weight(p.omega_1 * density / p.rho_0)
    expect = sorted((int(i), float(d), int(k)) for i, d, k, w in zip(ri, td, tk, plain) if w > 0)
    assert list(zip(live.robot.tolist(), live.dist.tolist(), live.target.tolist())) == expect
    assert np.all(live.plain_weight > 0)
    assert np.allclose(live.offset, (Q[live.target] - P[live.robot]) @ [1, 1j])
    assert len(live.robot) < len(ri)                                        # held targets are dropped


def _one_robot_two_targets(p):
    P, Q = np.array([[0.0, 0.0]]), np.array([[1.0, 0.0], [0.0, -0.5]])
    P, Q, _nb, ri, tk, td = _sensed(P, Q, p)
    density, _ = dens.local_density(P, ri, tk, td, 1, p, with_occupancy=False)
    return P, Q, dens.live_pairs(P, Q, ri, tk, td, density, 1, p)


def test_pair_weights_angle_term_eq9_eq10():
    p = ms.MeanShiftParams(omega_2=0.4)
    _, _, live = _one_robot_two_targets(p)
    w0, gnorm, _ = ms.pair_weights(live, np.zeros((1, 2)), None, p)
    assert gnorm[0] == 0 and np.array_equal(w0, live.plain_weight)        # grad h = 0: phi = 0, psi = 1
    # grad h_i along +x: the target at (1, 0) has phi = 0, the one at (0, -0.5) phi = 1/2
    w, _, cos = ms.pair_weights(live, np.array([[2.0, 0.0]]), None, p)
    k = {int(t): e for e, t in enumerate(live.target)}
    assert cos[k[0]] == pytest.approx(1.0) and cos[k[1]] == pytest.approx(0.0, abs=1e-12)
    assert w[k[0]] == pytest.approx(1.0)
    assert w[k[1]] == pytest.approx(dens.weight(np.array([p.omega_2 * 0.5 / p.rho_0]))[0])
    blocked = ms.pair_weights(live, np.array([[2.0, 0.0]]), np.array([True]), p)[0]
    assert np.array_equal(blocked, live.plain_weight)                      # a blocked robot has no angle term


@pytest.mark.parametrize("bandwidth", [0.0, 0.7])
def test_mean_shift_velocity_eq14(bandwidth):
    p = ms.MeanShiftParams(distance_bandwidth=bandwidth)
    P, Q, live = _one_robot_two_targets(p)
    w = np.array([0.25, 1.0])[live.target]
    v, positive, used = ms.mean_shift_velocity(live, w.copy(), 1, p)
    factor = np.exp(-live.dist ** 2 / (2 * bandwidth ** 2)) if bandwidth else np.ones(2)
    expect = p.kappa_rho * ((w * factor) @ (Q[live.target] - P[0])) / (w * factor).sum()
    assert positive[0] and np.allclose(used, w * factor) and np.allclose(v[0], expect)
    v, positive, _ = ms.mean_shift_velocity(live, np.zeros(2), 1, p)
    assert not positive[0] and np.all(v == 0)                              # every weight 0: v^p = 0


def test_capture_goes_straight_onto_the_nearest_free_target_and_shift_leaves_it():
    p = ms.MeanShiftParams(capture_unique=False)
    P, Q = np.array([[0.2, 0.0]]), np.array([[0.0, 0.0], [1.0, 0.0], [-1.0, 0.0]])
    P, Q, _nb, ri, tk, td = _sensed(P, Q, p)
    density, _ = dens.local_density(P, ri, tk, td, 1, p, with_occupancy=False)
    live = dens.live_pairs(P, Q, ri, tk, td, density, 1, p)
    w = np.ones(len(live.robot))
    cos = np.sign(live.offset.real)                                        # the cosines for a gradient along +x
    mean_shift, moves = np.zeros((1, 2)), Moves(1)
    captured, _ = ms.capture_and_shift(live, w, np.ones(1), cos, moves, np.array([1]), 1.0, 1, p)
    moves.apply(mean_shift, p.kappa_rho)
    assert captured[0] and np.allclose(mean_shift[0], p.kappa_rho * (Q[0] - P[0]))   # h_i = n: no shift
    mean_shift, moves = np.zeros((1, 2)), Moves(1)
    shifted, moved = ms.capture_and_shift(live, w, np.ones(1), cos, moves, np.array([0]), 1.0, 2, p)
    moves.apply(mean_shift, p.kappa_rho)
    assert not shifted[0] and moved[0] and np.allclose(mean_shift[0], p.kappa_rho * (Q[1] - P[0]))  # onto the +x target
    none, _ = ms.capture_and_shift(live, w, np.ones(1), cos, Moves(1), np.array([0]), 1.0, 2,
                                   ms.MeanShiftParams(capture=False, capture_unique=False))
    assert not none.any()


def test_guidance_eq12_eq13_heads_for_the_nearest_target_at_kappa_a():
    p = ms.MeanShiftParams()
    Q = np.array([[0.0, 0.0], [10.0, 0.0]])
    P = np.array([[3.0, 4.0], [0.5, 0.0], [14.0, 0.0]])
    v = ms.guidance_velocity(P, Q, np.array([True, False, True]), cKDTree(Q), p)
    assert np.allclose(v, [[-1.2, -1.6], [0, 0], [-2.0, 0.0]])


def _state(n, hop, at, stamp):
    return ms.MeanShiftState(hop_count=np.full(n, n), vacancy_hop=np.array(hop), vacancy_at=np.array(at, float),
                             vacancy_stamp=np.array(stamp, float), escaping=np.zeros(n, bool),
                             capturing=np.zeros(n, bool), shifting=np.zeros(n, bool), target_tree=None)


def test_vacancy_relay_moves_a_report_one_hop_per_cycle_and_keeps_its_stamp():
    p = ms.MeanShiftParams()
    P = np.array([[0.0, 0.0], [1.0, 0.0], [2.0, 0.0]])                     # a chain: 0 - 1 - 2
    Q = np.array([[-1.0, 0.0]])                                            # free, seen by robot 0 only
    P, Q, nb, ri, tk, td = _sensed(P, Q, p)
    live = dens.live_pairs(P, Q, ri, tk, td, dens.local_density(P, ri, tk, td, 3, p, False)[0], 3, p)
    nan = [np.nan, np.nan]
    before = _state(3, [3, 3, 3], [nan, nan, nan], [-np.inf] * 3)
    first = vac.vacancy_relay(P, Q, live, np.ones(len(live.robot)), before, nb, 0.5, 3, p)
    assert first.hop.tolist() == [0, 3, 3] and first.stamp.tolist() == [0.5, -np.inf, -np.inf]
    after = _state(3, first.hop, first.at, first.stamp)
    second = vac.vacancy_relay(P, Q, live, np.ones(len(live.robot)), after, nb, 0.6, 3, p)
    assert second.hop.tolist() == [0, 1, 3]                                # one hop further, not two
    assert np.allclose(second.at[1], Q[0]) and second.stamp[1] == 0.5
    stale = vac.vacancy_relay(P, Q, live, np.ones(len(live.robot)), after, nb, 0.5 + p.vacancy_ttl + 0.2, 3, p)
    assert stale.hop[1] == 3 and np.isnan(stale.at[1]).all()               # older than the TTL: dropped


def test_vacancy_escape_heads_for_the_report_only_for_stuck_robots_that_hold_one():
    P = np.array([[0.0, 0.0], [1.0, 0.0], [0.0, 2.0]])
    at = np.array([[-3.0, 0.0], [-3.0, 0.0], [np.nan, np.nan]])
    reports = vac.VacancyReports(np.array([2, 2, 3]), at, np.array([0.0, 0.0, -np.inf]), at @ [1, 1j])
    p = ms.MeanShiftParams()
    e = vac.vacancy_escape(P, reports, np.array([True, True, True]), 3, p)
    assert np.allclose(e, [[-2.0, 0.0], [-2.0, 0.0], [0.0, 0.0]])           # at vacancy_speed; no report: still
    e = vac.vacancy_escape(P, reports, np.array([False, True, True]), 3, p)
    assert np.allclose(e, [[0.0, 0.0], [-2.0, 0.0], [0.0, 0.0]])            # a robot that is not stuck: no escape


def test_yield_to_capturers_drops_only_the_push_into_a_capturing_neighbour():
    p = ms.MeanShiftParams()
    nb = ms.NeighbourPairs(np.array([0, 1]), np.array([1, 0]), np.array([0.4, 0.4]),
                           np.array([-0.4 + 0j, 0.4 + 0j]))                # robot 1 is 0.4 m to the +x of robot 0
    escape = np.array([[1.2, 1.6], [0.0, 0.0]])
    out = vac.yield_to_capturers(escape, np.array([True, False]), nb, np.array([False, True]), 2, p)
    assert np.allclose(out, [[0.0, 1.6], [0.0, 0.0]])                      # sideways part kept, speed not raised
    same = vac.yield_to_capturers(escape, np.array([True, False]), nb, np.array([False, False]), 2, p)
    assert np.array_equal(same, escape)
