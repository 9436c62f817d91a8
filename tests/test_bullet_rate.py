"""The physics rate and the solver: what the wheels track depends on the solver iterations per
simulated second (physics_hz x solver_iterations), not on the rate alone.

Bullet's solver (sequential impulses) runs ``solver_iterations`` passes over the wheel motors and
the wheel-ground contacts per physics step; a step it does not converge leaves part of the wheels'
velocity error to the next one. At 50 Hz with the default 10 iterations the solver gets half the
passes per simulated second of the default 100 Hz: the Burger's yaw rate on an arc falls far short
and a robot told to stop creeps on; with 20 iterations (the default's 1000 passes per second) both
are back within the bounds of the default (docs/physics.md, "The physics rate").
"""

import numpy as np

from swarm_bullet.robots import robot_profile
from swarm_bullet.worlds.bullet import BulletWorld


def arc_yaw_rate_error(profile_name: str, **options) -> float:
    """Achieved / commanded - 1 of the yaw rate on an arc (0.45 v_max, radius 4 r_body), by wheel
    speeds, mean over 1-3 s."""
    prof = robot_profile(profile_name)
    r, b = prof.wheel_radius, prof.wheel_separation
    v = 0.45 * prof.v_max
    om = v / (4 * prof.r_body)
    with BulletWorld(prof, dt=0.1, **options) as w:
        w.reset(np.zeros((1, 2)), np.zeros(1))
        rates = []
        for k in range(30):
            w.step_wheels((v - om * b / 2) / r, (v + om * b / 2) / r)
            if k >= 10:
                rates.append(w.body_velocities()[1][0])
    return float(np.mean(rates)) / om - 1.0


def coasting(**options) -> float:
    """How far (m) a paper-sim robot driving straight at 0.8 m/s travels after its wheels are set
    to 0, over 0.6 s."""
    prof = robot_profile("paper-sim")
    w_speed = 0.8 / prof.wheel_radius
    with BulletWorld(prof, dt=0.1, **options) as w:
        w.reset(np.zeros((1, 2)), np.zeros(1))
        for _ in range(10):
            w.step_wheels(w_speed, w_speed)
        x0 = float(w.positions[0, 0])
        for _ in range(6):
            w.step_wheels(0.0, 0.0)
        return float(w.positions[0, 0]) - x0


def test_at_50_hz_the_wheels_need_the_solver_passes_per_second_of_the_default():
    default = arc_yaw_rate_error("turtlebot3-burger")
    assert abs(default) < 0.05
    # half the passes per simulated second: the Burger's arc falls well over 5 % short
    assert arc_yaw_rate_error("turtlebot3-burger", physics_hz=50) < -0.10
    # the default's passes per second: within the 5 % bound again
    assert abs(arc_yaw_rate_error("turtlebot3-burger", physics_hz=50, solver_iterations=20)) < 0.05


def test_at_50_hz_a_stopping_robot_creeps_unless_the_solver_gets_its_passes():
    default = coasting()
    assert coasting(physics_hz=50) > 1.5 * default
    assert coasting(physics_hz=50, solver_iterations=20) < default + 0.002
