"""The law's rules for real conditions: a radio shorter than r_s (earshot_speed), failed neighbours
(capture_past_failed), a known localisation error (localisation_margin) and shift_commit."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial import cKDTree

from swarm_bullet.controllers import meanshift as ms
from swarm_bullet.controllers import meanshift_density as dens
from swarm_bullet.controllers import safety
from swarm_bullet.controllers.base import Sensed
from swarm_bullet.controllers.meanshift_commit import keep_shifting
from swarm_bullet.controllers.meanshift_tables import Moves
from swarm_bullet.controllers.meanshift_failures import drop_covered_targets
from swarm_bullet.controllers.meanshift_radio import approach_unheard
from swarm_bullet.errors import InputError
from swarm_bullet.metrics import all_on_targets, min_pair_distance
from swarm_bullet.worlds.kinematic import KinematicWorld


def _run(P0, Q, p, comm_range=None, active=None, bias=None, seconds=30.0):
    """A closed loop in the kinematic world; returns (converged, smallest true pair distance)."""
    world = KinematicWorld(0.1)
    world.reset(np.asarray(P0, float), np.zeros(len(P0)))
    rng = np.random.default_rng(0)
    state = ms.init(len(P0), Q, p, rng)
    closest = min_pair_distance(world.positions)
    offset = np.zeros_like(world.positions) if bias is None else bias
    while world.time < seconds and not all_on_targets(world.positions[active if active is not None else slice(None)],
                                                      Q, 0.05):
        sensed = Sensed(world.positions + offset, Q, 0.1, world.time, active, comm_range)
        v, state = ms.step(sensed, state, p, rng)
        world.step(v)
        closest = min(closest, min_pair_distance(world.positions))
    return all_on_targets(world.positions[active if active is not None else slice(None)], Q, 0.05), closest


def test_a_robot_out_of_earshot_approaches_until_it_hears_the_holder():
    P = np.array([[0.0, 0.0], [1.6, 0.0]])                                # 1 senses 0 (1.6 m) but does not hear it
    Q = np.array([[0.0, 0.0]])
    nb, *_ = ms.sense(P, cKDTree(Q), ms.MeanShiftParams())
    waiting = np.array([False, True])
    v = approach_unheard(P, Q, waiting, nb, 1.5, cKDTree(Q), 1.0)
    assert np.allclose(v, [[0.0, 0.0], [-1.0, 0.0]])
    assert np.all(approach_unheard(P, Q, waiting, nb, 1.7, cKDTree(Q), 1.0) == 0)   # heard: it waits
    assert np.all(approach_unheard(P, Q, waiting, nb, None, cKDTree(Q), 1.0) == 0)  # radio = sensing: never


def test_a_stranded_robot_joins_the_relay_with_a_short_radio():
    """A 3 x 3 lattice, 8 robots on it, the free target in the far corner and robot 8 standing 1.6 m
    outside the near side: with a 1.5 m radio nobody hears it, nor it anyone."""
    Q = np.array([[x, y] for x in range(3) for y in range(3)], float)
    P0 = np.vstack([Q[:-1], [[-1.6, 0.0]]])                               # q = (2, 2) free
    ok, closest = _run(P0, Q, ms.MeanShiftParams(), comm_range=1.5)
    assert ok and closest > 0.32 - 1e-9
    stuck, _ = _run(P0, Q, ms.MeanShiftParams(earshot_speed=0.0), comm_range=1.5, seconds=10.0)
    assert not stuck


def test_targets_a_failed_body_covers_are_dropped():
    p = ms.MeanShiftParams()
    P = np.array([[-0.1, 0.0], [0.25, 0.0]])                              # robot 1 failed 0.25 m from q_1,
    Q = np.array([[-1.0, 0.0], [0.0, 0.0]])                               # farther from it than robot 0
    nb, ri, tk, td, _ = ms.sense(P, cKDTree(Q), p)
    density, _ = dens.local_density(P, ri, tk, td, 2, p, with_occupancy=False)
    live = dens.live_pairs(P, Q, ri, tk, td, density, 2, p)
    assert 1 in live.target[live.robot == 0]
    kept = drop_covered_targets(live, P, Q, np.array([True, False]), p.r_s, 2 * p.r_body + p.body_clearance)
    assert 1 not in kept.target[kept.robot == 0] and 0 in kept.target[kept.robot == 0]
    same = drop_covered_targets(live, P, Q, np.array([True, True]), p.r_s, 2 * p.r_body + p.body_clearance)
    assert len(same.robot) == len(live.robot)


def test_a_robot_settles_beside_a_failed_one():
    """A failed robot stopped 0.42 m from a target: its avoidance push (16) holds the settling robot off
    the target unless capture_past_failed."""
    Q = np.array([[0.0, 0.0], [5.0, 0.0]])
    P0 = np.array([[0.0, 0.3], [0.42, -0.05]])
    active = np.array([True, False])
    ok, _ = _run(P0, Q, ms.MeanShiftParams(), active=active, seconds=5.0)
    assert ok
    held_off, _ = _run(P0, Q, ms.MeanShiftParams(capture_past_failed=False), active=active, seconds=5.0)
    assert not held_off


def _closest_head_on(clearance: float, r_body: float = 0.15) -> float:
    """Two robots driven head-on at 2 m/s under the pairwise bound, whose fixes are each 3 cm off away
    from the other (as sensed they are 6 cm farther apart than they are); the smallest true distance."""
    P = np.array([[-1.0, 0.0], [1.0, 0.0]])
    bias = np.array([[-0.03, 0.0], [0.03, 0.0]])
    closest = np.inf
    for _ in range(40):
        S = P + bias
        ni, nj, nd = safety.neighbour_pairs(S, 1.7)
        v = safety.bound_velocity(np.array([[2.0, 0.0], [-2.0, 0.0]]), S, ni, nj, nd, 0.1, r_body, 2.0,
                                  clearance=clearance)
        P = P + 0.1 * v
        closest = min(closest, float(np.linalg.norm(P[0] - P[1])))
    return closest


def test_localisation_margin_keeps_bodies_apart_under_a_bias():
    p = ms.MeanShiftParams(localisation_margin=0.03)
    assert p.body_clearance == pytest.approx(p.bound_clearance + 0.06)
    assert _closest_head_on(p.body_clearance) >= 2 * p.r_body + p.bound_clearance - 1e-9
    assert _closest_head_on(p.bound_clearance) < 2 * p.r_body                # without it: the bodies overlap
    with pytest.raises(InputError, match="localisation_margin must be >= 0"):
        ms.MeanShiftParams(localisation_margin=-0.01)


def test_keep_shifting_continues_only_toward_a_target_still_free_and_nearest():
    live = dens.LivePairs(robot=np.array([0, 0]), target=np.array([3, 4]), dist=np.array([0.3, 0.6]),
                          density=np.zeros(2), plain_weight=np.ones(2), offset=np.array([0.3 + 0j, -0.6 + 0j]))
    w = np.array([1.0, 1.0])

    def once(goal_before, holder_ok=True, w=w):
        goal, capturing, shifting = np.array([3]), np.array([True]), np.array([False])
        mean_shift, moves = np.zeros((1, 2)), Moves(1)
        keep_shifting(live, w, np.array([goal_before]), goal, capturing, shifting, moves,
                      lambda r, k, d: np.full(len(r), holder_ok))
        moves.apply(mean_shift, 10.0)
        return goal[0], bool(shifting[0]), mean_shift[0]

    assert once(4)[:2] == (4, True) and np.allclose(once(4)[2], [-6.0, 0.0])   # committed: goes on to q_4
    assert once(-1)[:2] == (3, False)                                     # no shift last cycle: captures q_3
    assert once(4, holder_ok=False)[:2] == (3, False)                     # a neighbour is nearer q_4
    assert once(4, w=np.array([1.0, 0.0]))[:2] == (3, False)              # q_4 no longer looks free


def test_literal_turns_the_new_rules_off():
    literal = ms.MeanShiftParams(variant="literal").resolved()
    assert literal.earshot_speed == 0 and not literal.capture_past_failed and not literal.shift_commit
