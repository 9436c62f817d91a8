"""`hold_radius` (a goal tolerance): a robot that sees a target at the edge of its range sees every robot
held on that target, so it never takes an occupied target for a vacancy (the stall of the one-robot-wide
mazes with the hold as first built: docs/controller.md, "A goal tolerance on the target")."""

from __future__ import annotations

import numpy as np

from swarm_bullet.controllers import meanshift as ms
from swarm_bullet.controllers.base import Sensed
from swarm_bullet.metrics import all_on_targets
from swarm_bullet.worlds.kinematic import KinematicWorld

HOLD = 0.02


def _one_step(P, Q, hold):
    P, Q = np.asarray(P, float), np.asarray(Q, float)
    params = ms.MeanShiftParams(hold_radius=hold)
    rng = np.random.default_rng(0)
    return ms.step(Sensed(P, Q, 0.1), ms.init(len(P), Q, params, rng), params, rng)


def test_a_target_seen_at_the_edge_of_the_range_is_not_free_while_a_robot_is_held_on_it():
    p = ms.MeanShiftParams()
    # robot 0 is held 1.5 cm off target 0; robot 1 sits on target 1, which is 1.69 m from target 0 (inside
    # r_s = 1.7 m), robot 0 being 1.705 m from robot 1 (outside r_s): robot 1 sees target 0 but not robot 0
    Q = [[0.0, 0.0], [-1.69, 0.0]]
    P = [[0.015, 0.0], [-1.69, 0.0]]
    assert np.hypot(1.69 + 0.015, 0.0) > p.r_s > 1.69
    v, state = _one_step(P, Q, HOLD)
    assert state.capturing.all() and not state.shifting.any()
    assert np.linalg.norm(v[0]) == 0.0                                    # robot 0 is held
    assert state.vacancy_hop[1] == len(P)                                     # robot 1 reports no vacancy (hop n) ...
    assert np.isnan(state.vacancy_at[1]).all()                           # ... not target 0, where robot 0 stands


def test_a_free_target_inside_the_range_less_the_hold_is_still_reported():
    # the same pair of targets 1.6 m apart, target 0 free: robot 1 reports it, with or without the hold
    Q = [[0.0, 0.0], [-1.6, 0.0]]
    P = [[5.0, 5.0], [-1.6, 0.0]]
    for hold in (0.0, HOLD):
        _, state = _one_step(P, Q, hold)
        assert state.vacancy_hop[1] == 0 and state.vacancy_at[1].tolist() == [0.0, 0.0]


def test_held_robots_at_the_edge_of_a_blocked_robots_range_do_not_stall_a_strand():
    """A one-robot-wide strand with robots held just off their targets: the robots arriving later reach
    the free targets at the far end, however the held robots stand relative to the edge of their range."""
    p = ms.MeanShiftParams(hold_radius=HOLD)
    Q = np.c_[np.arange(12.0), np.zeros(12)]                              # 1 m apart, in a row
    rng = np.random.default_rng(3)
    settled = Q[:8] + np.c_[rng.uniform(-HOLD, HOLD, 8), rng.uniform(-HOLD, HOLD, 8)] * 0.7
    P = np.vstack([settled, [[-1.0, 0.8], [-1.0, -0.8], [-2.0, 0.0], [-2.5, 0.9]]])
    world = KinematicWorld(0.1)
    world.reset(P, np.zeros(len(P)))
    state = ms.init(len(P), Q, p, rng)
    while world.time < 60.0 and not all_on_targets(world.positions, Q, 0.05):
        v, state = ms.step(Sensed(world.positions, Q, 0.1, world.time), state, p, rng)
        world.step(v)
    assert all_on_targets(world.positions, Q, 0.05), f"not converged in {world.time:.1f} s"


def test_the_literal_reading_ignores_the_hold():
    """"literal" has no capture, so no robot is held and Q_i keeps the full r_s: the printed equations."""
    P = [[0.015, 0.0], [-1.69, 0.0]]
    Q = [[0.0, 0.0], [-1.69, 0.0]]
    out = []
    for hold in (0.0, HOLD):
        params = ms.MeanShiftParams(variant="literal", hold_radius=hold)
        rng = np.random.default_rng(0)
        v, state = ms.step(Sensed(np.asarray(P), np.asarray(Q), 0.1), ms.init(2, np.asarray(Q), params, rng),
                           params, rng)
        out.append((v, state.hop_count))
    np.testing.assert_array_equal(out[0][0], out[1][0])
    np.testing.assert_array_equal(out[0][1], out[1][1])
