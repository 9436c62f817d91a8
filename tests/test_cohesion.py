"""The climb rule (controllers/cohesion.py): free targets move to the shape's ends when m > n."""

import numpy as np

from swarm_bullet.controllers import CONTROLLERS, Sensed
from swarm_bullet.controllers.cohesion import climb_goals, target_depths, target_graph, with_climb
from swarm_bullet.metrics import connected_parts

LINE = np.c_[np.arange(9.0), np.zeros(9)]                  # 9 targets 1 m apart; the centre is target 4


def test_depths_are_hops_from_the_centre_and_peeling_them_keeps_the_rest_connected():
    assert target_depths(target_graph(LINE, 1.0)).tolist() == [4, 3, 2, 1, 0, 1, 2, 3, 4]
    apart = np.r_[LINE[:5], LINE[:2] + [20.0, 0.0]]        # a second, smaller piece: depth -1
    assert target_depths(target_graph(apart, 1.0)).tolist() == [2, 1, 0, 1, 2, -1, -1]
    from swarm_bullet.shapes import make_shape

    Q = make_shape("dna", 120, 1.0).targets
    depth = target_depths(target_graph(Q, 1.0))
    order = np.lexsort((np.arange(len(Q)), -depth))        # deepest first
    for k in range(0, len(Q) - 1, 7):
        assert connected_parts(Q[np.sort(order[k:])], 1.0) == 1


def test_a_robot_next_to_a_shallower_free_target_climbs_to_it():
    graph, depth = target_graph(LINE, 1.0), target_depths(target_graph(LINE, 1.0))
    P = LINE[[0, 1, 2, 6, 7]].copy()                        # targets 3, 4, 5 and 8 free
    goals = climb_goals(P, LINE, graph, depth, np.full(5, -1), np.ones(5, bool), on_radius=0.05, free_radius=0.5)
    assert goals.tolist() == [-1, -1, 3, 5, -1]             # 2 -> 3 and 6 -> 5; 0, 1, 7 have held parents
    # a failed robot does not climb; a body near the free target (not on it) keeps it from being free
    dead = np.array([False, False, True, False, False])
    assert climb_goals(P, LINE, graph, depth, np.full(5, -1), ~dead, on_radius=0.05,
                       free_radius=0.5).tolist() == [-1, -1, -1, 5, -1]
    blocked = np.r_[P, [[3.3, 0.0]]]
    goals = climb_goals(blocked, LINE, graph, depth, np.full(6, -1), np.ones(6, bool), on_radius=0.05, free_radius=0.5)
    assert goals[2] == -1 and goals[3] == 5


def test_a_goal_is_kept_until_reached_or_taken():
    graph, depth = target_graph(LINE, 1.0), target_depths(target_graph(LINE, 1.0))
    active = np.ones(2, bool)
    midway = np.array([[2.5, 0.0], [8.0, 0.0]])
    kept = climb_goals(midway, LINE, graph, depth, np.array([3, -1]), active, on_radius=0.05, free_radius=0.5)
    assert kept[0] == 3
    arrived = climb_goals(np.array([[3.0, 0.0], [8.0, 0.0]]), LINE, graph, depth, np.array([3, -1]), active,
                          on_radius=0.05, free_radius=0.5)
    assert arrived[0] in (-1, 4)                             # reached: the goal is spent (it may climb on)
    other = np.array([[2.5, 0.0], [3.02, 0.0]])              # someone else got there first
    assert climb_goals(other, LINE, graph, depth, np.array([3, -1]), active, on_radius=0.05,
                       free_radius=0.5)[0] != 3


def test_with_climb_closes_a_gap_the_law_leaves_open():
    """Robots on both ends of a line with the centre free: with the climb rule they close up around
    the centre and the held targets become one piece; the law alone (without its own spare_targets
    rule, which closes this gap too: tests/test_meanshift_real.py) leaves the gap."""
    spec = CONTROLLERS["meanshift"]
    params = spec.make_params("paper-sim", {"spare_targets": 0.0})
    parts = {}
    for name, s in (("law", spec), ("climb", with_climb(spec))):
        P = LINE[[0, 1, 2, 6, 7, 8]].copy()
        state = s.init(len(P), LINE, params, np.random.default_rng(0))
        rng = np.random.default_rng(1)
        for k in range(150):
            v, state = s.step(Sensed(P, LINE, 0.1, 0.1 * k), state, params, rng)
            P = P + 0.1 * v
        d = np.linalg.norm(P[:, None] - LINE[None], axis=2)
        assert (d.min(axis=1) < 0.05).all(), name                # every robot on a target
        parts[name] = connected_parts(LINE[d.argmin(axis=1)], 1.0)
    assert parts == {"law": 2, "climb": 1}


def test_a_robot_that_a_failed_robot_depends_on_stays():
    graph, depth = target_graph(LINE, 1.0), target_depths(target_graph(LINE, 1.0))
    P = LINE[[5, 6]].copy()                                # target 4 (the centre) free
    working = np.ones(2, bool)
    assert climb_goals(P, LINE, graph, depth, np.full(2, -1), working, on_radius=0.05,
                       free_radius=0.5).tolist() == [4, -1]
    # robot 1 on the deeper target 6 has failed: robot 0 stays, or robot 1 would be cut off
    assert climb_goals(P, LINE, graph, depth, np.full(2, -1), np.array([True, False]), on_radius=0.05,
                       free_radius=0.5).tolist() == [-1, -1]
