"""(U6) the speed-up cap `[bullet] accel_limit` (diff_drive.limit_acceleration): a robot launched
from rest to a high speed spins its wheels on the ground without it, and does not with it."""

import numpy as np
import pybullet as p
import pytest

from swarm_bullet.diff_drive import limit_acceleration
from swarm_bullet.robots import ROBOT_PROFILES
from swarm_bullet.worlds.bullet import BulletWorld


def test_speed_ups_are_capped_and_slowing_down_is_not():
    v_now = np.array([0.0, 1.5, 1.5, -0.2, 0.0])
    v = np.array([1.6, 0.2, -1.0, -1.6, -0.3])
    w_now = np.array([0.0, 8.0, 0.0, 0.0, 0.0])
    w = np.array([10.0, 1.0, 0.0, 0.0, 0.0])
    v2, w2 = limit_acceleration(v, w, v_now, w_now, acceleration=5.0, half_track=0.1, dt=0.1)
    # up by at most 0.5 m/s the same way; braking to 0.2 untouched; braking through 0 stops 0.5 past it
    assert v2 == pytest.approx([0.5, 0.2, -0.5, -0.7, -0.3])
    # omega by at most 0.5 / 0.1 = 5 rad/s per period; slowing a spin down is not limited
    assert w2 == pytest.approx([5.0, 1.0, 0.0, 0.0, 0.0])


def launch_slip(accel_limit: float) -> tuple[float, float]:
    """(largest wheel rim speed minus body speed, final speed) of a paper-sim robot told to go from
    rest to 1.6 m/s straight ahead, over 8 control periods."""
    prof = ROBOT_PROFILES["paper-sim"]
    worst = 0.0
    with BulletWorld(prof, dt=0.1, accel_limit=accel_limit) as w:
        w.reset(np.array([[0.0, 0.0]]), np.array([0.0]))
        for _ in range(8):
            w.step(np.array([[1.6, 0.0]]))
            v, _ = w.body_velocities()
            body, cid = int(w._bodies[0]), w.client
            rims = [p.getJointState(body, j, physicsClientId=cid)[1] * w.params.wheel_radius for j in w._wheel_idx]
            worst = max(worst, max(rims) - float(v[0]))
    return worst, float(v[0])


def test_a_launch_spins_the_wheels_unless_the_speed_up_is_capped():
    free_slip, free_v = launch_slip(0.0)
    capped_slip, capped_v = launch_slip(4.9)
    assert free_slip > 0.5            # the rims run ahead of the body by more than 0.5 m/s
    assert capped_slip < 0.1          # 4.9 m/s^2 is within what the tyres give (~1 g, friction 1)
    assert free_v == pytest.approx(1.6, abs=0.05) and capped_v == pytest.approx(1.6, abs=0.05)
