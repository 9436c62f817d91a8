"""The turn floor (U2') of the unicycle transform: slow commands turn the heading as a fast one would."""

import numpy as np
import pytest

from swarm_bullet.diff_drive import UnicycleParams, transform, unicycle_commands
from swarm_bullet.robots import ROBOT_PROFILES


def test_turn_floor_scales_only_slow_commands_and_leaves_v():
    theta = np.zeros(4)
    f = np.array([[0.0, 0.1], [0.3, -0.2], [0.0, 3.0], [0.0, 0.0]])      # slow, slow, fast, none
    v0, w0 = unicycle_commands(f, theta, 5.0)
    v1, w1 = unicycle_commands(f, theta, 5.0, turn_speed=2.0)
    np.testing.assert_allclose(v1, v0)                                  # (U1) untouched
    speed = np.linalg.norm(f, axis=1)
    np.testing.assert_allclose(w1[:2], w0[:2] * 2.0 / speed[:2])        # as if |f| were 2 m/s
    assert w1[2] == w0[2] and w1[3] == 0.0                              # fast: (U2); no command: no turn
    assert UnicycleParams.from_profile(ROBOT_PROFILES["paper-sim"], 0.1).turn_speed == 0.0
    assert UnicycleParams.from_profile(ROBOT_PROFILES["paper-sim"], 0.1, turn_fraction=0.5).turn_speed == 1.0
    with pytest.raises(ValueError):
        UnicycleParams.from_profile(ROBOT_PROFILES["paper-sim"], 0.1, turn_fraction=-1.0)


def _approach(turn_fraction: float, steps: int = 40) -> tuple[float, float]:
    """A unicycle driven by a capture move f = 10 (q - p) toward a point 15 cm to its left:
    returns (distance to q at the end, heading error in degrees at the end)."""
    prm = UnicycleParams.from_profile(ROBOT_PROFILES["paper-sim"], 0.1, turn_fraction=turn_fraction)
    p, theta, q = np.zeros(2), 0.0, np.array([0.0, 0.15])
    for _ in range(steps):
        v, omega, _, _ = transform((10.0 * (q - p))[None], np.array([theta]), prm)
        for _ in range(50):                                             # integrate the held command
            p = p + 0.002 * v[0] * np.array([np.cos(theta), np.sin(theta)])
            theta += 0.002 * omega[0]
    d = float(np.linalg.norm(q - p))
    error = np.degrees(np.arccos(np.clip(np.dot([np.cos(theta), np.sin(theta)], (q - p) / d), -1.0, 1.0)))
    return d, float(error)


def test_without_the_floor_a_capture_move_spirals_and_with_it_reaches_the_point():
    d0, err0 = _approach(0.0)
    d1, _ = _approach(1.0)
    # (U2): the heading error holds near arccos(k_omega d) and d shrinks as d^3: still > 1.5 cm after 4 s
    assert d0 > 0.015 and err0 > 80.0
    assert abs(np.cos(np.radians(err0)) - 5.0 * d0) < 0.02             # cos(phi) = k_omega d, k_omega = 5 / m
    assert d1 < 1e-3                                                    # (U2'): on the point
