"""U5's spin wobble (diff_drive.limit_closing(wobble=...), [bullet] spin_wobble): a robot spinning in
place next to a neighbour along its heading line is slowed; one whose slip cannot reach the
neighbour is not."""

import numpy as np

from swarm_bullet.diff_drive import limit_closing
from swarm_bullet.robots import ROBOT_PROFILES
from swarm_bullet.worlds.bullet import BulletWorld

R = 0.15


def spin_next_to(neighbour_angle: float, wobble: float, gap: float = 0.03, omega: float = -10.0):
    """Robot 0 at the origin heading +x, commanded to spin in place at `omega` rad/s; robot 1
    standing at distance 2 R + gap in direction `neighbour_angle`. Returns robot 0's (v, omega)."""
    d = 2 * R + gap
    pos = np.array([[0.0, 0.0], [d * np.cos(neighbour_angle), d * np.sin(neighbour_angle)]])
    v, om = limit_closing(np.array([0.0, 0.0]), np.array([omega, 0.0]), pos, np.zeros(2), r_body=R,
                          v_max=2.0, dt=0.1, deceleration=4.9, wobble=wobble)
    return v[0], om[0]


def test_a_spin_is_free_without_wobble_and_slowed_with_it_toward_the_heading_line():
    for angle in (0.0, np.pi):              # the neighbour ahead or behind: the slip reaches it
        assert spin_next_to(angle, 0.0)[1] == -10.0
        slowed = spin_next_to(angle, 0.017)[1]
        assert -10.0 < slowed < 0.0
        assert spin_next_to(angle, 0.017, gap=0.0)[1] == -10.0 * 0.25   # no gap left: the turn floor
    # a slower spin (0.2 rad per period) 2.5 cm from a neighbour (5 mm beyond the clearances): slowed with the neighbour ahead, not
    # with it abeam, where the slip along the heading stays nearly perpendicular to it
    assert spin_next_to(0.0, 0.017, gap=0.025, omega=-2.0)[1] > -2.0
    assert spin_next_to(np.pi / 2, 0.017, gap=0.025, omega=-2.0)[1] == -2.0
    # far away: nothing to limit
    assert spin_next_to(0.0, 0.017, gap=1.0)[1] == -10.0


def test_the_bullet_world_passes_spin_wobble_to_u5():
    prof = ROBOT_PROFILES["paper-sim"]
    pos = np.array([[0.0, 0.0], [2 * R + 0.03, 0.0]])
    f = np.array([[0.0, -2.0], [0.0, 0.0]])    # sideways to the heading: a spin in place
    sent = {}
    for wobble in (0.0, 0.017):
        with BulletWorld(prof, spin_wobble=wobble) as w:
            w.reset(pos, np.zeros(2))
            w.step(f)
            sent[wobble] = w.last_commands[1][0]
    assert sent[0.0] < -5.0                     # (U2): omega = k h_perp . f, unlimited by U5
    assert sent[0.0] < sent[0.017] < 0.0
