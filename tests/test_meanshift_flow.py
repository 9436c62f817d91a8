"""The target-flow mechanisms of the improved variant: capture_unique, capture_gain, vacancy_skip_seen,
shift_follow (each a MeanShiftParams field), one at a time and in a closed loop on a one-robot-wide strand."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial import cKDTree

from swarm_bullet.controllers import meanshift as ms
from swarm_bullet.controllers.meanshift_tables import Moves
from swarm_bullet.controllers import meanshift_density as dens
from swarm_bullet.controllers import meanshift_vacancy as vac
from swarm_bullet.controllers.base import Sensed
from swarm_bullet.errors import InputError
from swarm_bullet.metrics import all_on_targets, min_pair_distance
from swarm_bullet.placement import start_positions
from swarm_bullet.worlds.kinematic import KinematicWorld


def test_nearest_holder_prefers_the_nearer_robot_then_the_lower_index():
    p = ms.MeanShiftParams()
    P = np.array([[0.2, 0.0], [-0.2, 0.0], [0.0, 0.5]])                  # 0 and 1 tie for q = (0, 0)
    Q = np.array([[0.0, 0.0], [0.0, 0.6]])
    nb, *_ = ms.sense(P, cKDTree(Q), p)
    ties = ms.nearest_holder(nb, P, Q, np.array([0, 1]), np.array([0, 0]), np.array([0.2, 0.2]), 3)
    assert ties.tolist() == [True, False]
    nearer = ms.nearest_holder(nb, P, Q, np.array([2, 0]), np.array([1, 1]),
                               np.array([0.1, np.hypot(0.2, 0.6)]), 3)
    assert nearer.tolist() == [True, False]


def _capture(P, Q, p):
    P, Q = np.asarray(P, float), np.asarray(Q, float)
    nb, ri, tk, td, _ = ms.sense(P, cKDTree(Q), p)
    density, _ = dens.local_density(P, ri, tk, td, len(P), p, with_occupancy=False)
    live = dens.live_pairs(P, Q, ri, tk, td, density, len(P), p)
    w = np.ones(len(live.robot))
    mean_shift, moves = np.zeros((len(P), 2)), Moves(len(P))
    out = ms.capture_and_shift(live, w, np.zeros(len(P)), np.zeros(len(w)), moves, np.full(len(P), len(P)),
                               1.0, len(P), p, P, Q, nb)
    moves.apply(mean_shift, ms.capture_gains(nb, len(P), p))
    return out, mean_shift


def test_capture_unique_lets_only_one_of_two_equally_near_robots_capture():
    P, Q = [[0.21, 0.0], [-0.21, 0.0]], [[0.0, 0.0], [5.0, 0.0]]          # a tie for q_0
    (both, _), _ = _capture(P, Q, ms.MeanShiftParams(capture_unique=False))
    assert both.tolist() == [True, True]                                  # without it: both capture (and press)
    (one, _), _ = _capture(P, Q, ms.MeanShiftParams(capture_unique=True))
    assert one.tolist() == [True, False]


def test_capture_gain_applies_only_to_robots_without_a_close_neighbour():
    p = ms.MeanShiftParams(capture_gain=10.0)
    P = np.array([[0.0, 0.3], [3.0, 0.3], [3.45, 0.3]])                  # robot 0 alone, 1 and 2 within r_avoid
    Q = np.array([[0.0, 0.0], [3.0, 0.0], [3.45, 1.0]])
    nb, *_ = ms.sense(P, cKDTree(Q), p)
    assert ms.capture_gains(nb, 3, ms.MeanShiftParams(capture_gain=0.0)) == p.kappa_rho
    assert ms.capture_gains(nb, 3, p).tolist() == [10.0, p.kappa_rho, p.kappa_rho]
    (captured, _), mean_shift = _capture(P[:1], Q[:1], p)
    assert captured[0] and np.allclose(mean_shift[0], 10.0 * (Q[0] - P[0]))


def test_new_fields_are_checked_by_their_rules():
    with pytest.raises(InputError, match="capture_gain must be >= 0"):
        ms.MeanShiftParams(capture_gain=-1.0)
    with pytest.raises(InputError, match="shift_follow must be true or false"):
        ms.MeanShiftParams(shift_follow=1)
    literal = ms.MeanShiftParams(variant="literal", shift_follow=True, capture_gain=5.0, capture_unique=True,
                                 vacancy_skip_seen=True).resolved()
    assert not (literal.shift_follow or literal.capture_unique or literal.vacancy_skip_seen)
    assert literal.capture_gain == 0.0


def test_skip_seen_adopts_the_next_freshest_report_instead_of_one_in_range():
    p_plain, p_skip = ms.MeanShiftParams(vacancy_skip_seen=False), ms.MeanShiftParams(vacancy_skip_seen=True)
    P = np.array([[0.0, 0.0], [1.0, 0.0], [-1.0, 0.0]])                   # robot 0 hears 1 and 2
    Q = np.array([[9.0, 9.0]])                                            # no target in anyone's range
    nb, ri, tk, td, _ = ms.sense(P, cKDTree(Q), p_plain)
    live = dens.live_pairs(P, Q, ri, tk, td, np.zeros(len(ri)), 3, p_plain)
    at = np.array([[np.nan, np.nan], [0.5, 0.5], [-8.0, 0.0]])            # 1 reports a vacancy in 0's range
    state = ms.MeanShiftState(hop_count=np.full(3, 3), vacancy_hop=np.array([3, 1, 2]), vacancy_at=at,
                              vacancy_stamp=np.array([-np.inf, 1.0, 0.9]), escaping=np.zeros(3, bool),
                              capturing=np.zeros(3, bool), shifting=np.zeros(3, bool), target_tree=None)
    w = np.zeros(0)
    plain = vac.vacancy_relay(P, Q, live, w, state, nb, 1.2, 3, p_plain)
    skip = vac.vacancy_relay(P, Q, live, w, state, nb, 1.2, 3, p_skip)
    assert np.allclose(plain.at[0], [0.5, 0.5])                           # the freshest, though seen taken
    assert np.allclose(skip.at[0], [-8.0, 0.0]) and skip.hop[0] == 3 and skip.stamp[0] == 0.9


def test_shift_follow_moves_onto_the_target_a_shifting_neighbour_leaves():
    p = ms.MeanShiftParams(shift_follow=True)
    Q = np.array([[0.0, 0.0], [1.0, 0.0], [2.0, 0.0]])
    P = np.array([[0.0, 0.0], [1.0, 0.0]])                                # 1 shifts toward q_2, 0 is behind it
    target_tree = cKDTree(Q)
    nb, ri, tk, td, _ = ms.sense(P, target_tree, p)
    grad = np.array([[1.0, 0.0], [1.0, 0.0]])                              # away from the blocked robots at -x
    capturing, shifting = np.array([True, False]), np.array([False, True])
    moves = Moves(2)
    args = (P, Q, nb, nb, ms.SensedTargets(ri, tk, td, p.r_s, target_tree))
    rest = (grad, np.ones(2), capturing.copy(), shifting.copy(), moves, np.array([1, 2]), 1.0, 2, p)
    ms.follow_shifts(*args, np.array([False, True]), *rest)
    assert rest[3].tolist() == [True, True] and not rest[2][0]
    assert moves.moved.tolist() == [True, False] and np.isclose(moves.offset[0], complex(*(Q[1] - P[0])))
    for leaving, gradient, hops in (([False, False], grad, [1, 2]),     # nobody ahead is leaving: no move
                                    ([False, True], grad, [2, 2]),      # the leaver's hop count is not above 0's
                                    ([False, True], -grad, [1, 2])):    # the leaver is toward the blocked side
        still = Moves(2)
        ms.follow_shifts(*args, np.array(leaving), gradient, np.ones(2), capturing.copy(), shifting.copy(), still,
                         np.array(hops), 1.0, 2, p)
        assert not still.moved.any()


def test_one_robot_wide_strand_converges_without_contact():
    Q = np.c_[np.arange(24.0), np.zeros(24)]                              # a 24 m line, one robot wide
    p = ms.MeanShiftParams()
    P0, H0 = start_positions(Q, 24, 2, "around")
    world = KinematicWorld(0.1)
    world.reset(P0, H0)
    rng = np.random.default_rng(2)
    state = ms.init(24, Q, p, rng)
    closest = min_pair_distance(P0)
    while world.time < 60.0 and not all_on_targets(world.positions, Q, 0.05):
        v, state = ms.step(Sensed(world.positions, Q, 0.1, world.time), state, p, rng)
        world.step(v)
        closest = min(closest, min_pair_distance(world.positions))
    assert all_on_targets(world.positions, Q, 0.05), f"not converged in {world.time:.1f} s"
    assert closest > 2 * p.r_body + p.bound_clearance - 1e-9


def test_hold_radius_stops_a_settled_robot_within_it_and_only_there():
    Q = np.array([[0.0, 0.0], [3.0, 0.0], [6.0, 0.0]])
    P = np.array([[0.0, 0.01], [3.0, 0.04], [9.0, 0.0]])                 # 1 cm, 4 cm off; one far away
    rng = np.random.default_rng(0)
    moving = {}
    for hold in (0.0, 0.02):
        params = ms.MeanShiftParams(hold_radius=hold)
        v, state = ms.step(Sensed(P, Q, 0.1), ms.init(3, Q, params, rng), params, rng)
        assert state.capturing[:2].all() and not state.shifting.any()
        moving[hold] = np.linalg.norm(v, axis=1)
    assert moving[0.0][0] > 0.05 and moving[0.0][1] > 0.2                 # capture gain 10/s x the error
    assert moving[0.02][0] == 0.0                                         # held: the command is exactly 0
    np.testing.assert_array_equal(moving[0.02][1:], moving[0.0][1:])      # outside the radius: unchanged


def test_hold_radius_must_stay_below_the_stage_tolerance():
    from swarm_bullet.scenario import controller_params, parse_scenario
    table = {"controller": "meanshift", "swarm": {"n": 3}, "params": {"hold_radius": 0.05},
             "stages": [{"shape": "star", "tolerance": 0.05}]}
    with pytest.raises(InputError, match=r"hold\.toml: params\.hold_radius must be below every stage's tolerance"):
        controller_params(parse_scenario(table, "hold.toml"))
    table["params"]["hold_radius"] = 0.02
    assert controller_params(parse_scenario(table, "hold.toml")).hold_radius == 0.02
