"""The differential-drive model: planar velocity command -> unicycle (v, omega) -> wheel speeds.

Shared by every world with wheels: the bullet world sends the wheel speeds to pybullet's motors,
the unicycle world integrates them kinematically. `drive_commands` is the whole chain a world runs
on the planar commands before its wheels: (U1)-(U3), the safety limit (U5), then (U4).

The paper (Sec. IV.B) turns its planar control command (11) into a linear and an angular speed
"based on the results in [32]", i.e. Zhao, Dimarogonas, Sun and Bauso, "A general approach to
coordination control of mobile agents with motion constraints", IEEE TAC 63(5), 2018. For a
unicycle with heading ``theta`` and a desired planar velocity ``f`` that transform is

    h      = (cos theta, sin theta),   h_perp = (-sin theta, cos theta)
    v      = h . f                                              (U1)
    omega  = k_omega * h_perp . f                               (U2)

so the robot drives at the component of ``f`` along its heading (backwards if ``f`` points behind
it) and turns towards ``f`` at a rate proportional to the sideways component. ``k_omega`` has
units 1/m (omega in rad/s from f in m/s).

The robot's limits are then applied without changing the path's curvature omega / v:

    s      = min(1, v_max / |v|, omega_max / |omega|)
    (v, omega) <- (s v, s omega)                                (U3)

and the differential-drive kinematics give the wheel angular speeds (rad/s)

    w_left  = (v - omega b / 2) / r,  w_right = (v + omega b / 2) / r      (U4)

with wheel radius ``r`` and wheel separation ``b``.

Choice of ``k_omega``: with f fixed, (U2) turns the heading error phi towards f as
d phi/dt = -k_omega |f| sin phi, and the controller holds its command for a period dt, so the
sampled heading error evolves as phi' = phi (1 - k_omega |f| dt) near alignment: the gain scales
with 1 / (v_max dt), not as one number for every robot. The default is

    k_omega = c / (v_max dt),   c = 1                            (U5)

(dead-beat heading correction at full speed; slower, never oscillating, below it). Measured with
the bullet world at 10 Hz (16 robots each following random planar commands, speed 0.2-1 v_max,
direction a random walk of 0.1 or 0.3 rad per step; error = mean |p_dot - f| / mean |f|):

    c              0.4    0.6    0.8    1.0    1.2    1.5
    Burger  0.1    11.8%  9.3%   8.0%   7.4%   6.9%   6.6%
    Burger  0.3    34.1%  28.9%  27.2%  27.1%  28.0%  30.8%
    paper   0.1    11.4%  8.9%   7.5%   6.6%   6.0%   7.0%
    paper   0.3    33.4%  27.0%  23.3%  21.5%  21.2%  24.9%

Both profiles have their best value near c = 1 for fast-changing commands and gain little above
it for smooth ones; a fixed gain in 1/m cannot serve both (the best 1/m value differs ninefold:
about 45 for the Burger, 5 for the paper-sim robot).

All functions are pure and vectorised over robots (arrays of shape (n,) or (n, 2)).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree

#: The dimensionless gain c of (U5); see the module docstring for the measurement.
K_OMEGA_C = 1.0


def default_k_omega(v_max: float, dt: float, c: float = K_OMEGA_C) -> float:
    """(U5): k_omega = c / (v_max dt) in 1/m."""
    if not (v_max > 0 and dt > 0):
        raise ValueError(f"v_max and dt must be positive, got {v_max!r}, {dt!r}")
    return c / (v_max * dt)


@dataclass(frozen=True)
class UnicycleParams:
    """Parameters of the transform: the gain (U2), the limits (U3) and the wheel geometry (U4)."""

    k_omega: float              # 1/m, turning gain of (U2)
    v_max: float                # m/s, |v| limit
    omega_max: float            # rad/s, |omega| limit
    wheel_radius: float         # m
    wheel_separation: float     # m
    turn_speed: float = 0.0     # m/s, (U2'): a command slower than this turns as fast as one at this speed; 0 = (U2)

    def __post_init__(self) -> None:
        for name in ("v_max", "omega_max", "wheel_radius", "wheel_separation"):
            value = getattr(self, name)
            if not (np.isfinite(value) and value > 0):
                raise ValueError(f"{name} must be a positive number, got {value!r}")
        if not (np.isfinite(self.k_omega) and self.k_omega >= 0):
            raise ValueError(f"k_omega must be a non-negative number, got {self.k_omega!r}")
        if not (np.isfinite(self.turn_speed) and self.turn_speed >= 0):
            raise ValueError(f"turn_speed must be a non-negative number, got {self.turn_speed!r}")

    @classmethod
    def from_profile(cls, profile, dt: float, k_omega: float | None = None,
                     turn_fraction: float = 0.0) -> "UnicycleParams":
        """Parameters for a `swarm_bullet.robots.RobotProfile` run at control period ``dt``.

        ``k_omega=None`` uses the default (U5), c / (v_max dt). ``turn_fraction``: the turn floor
        (U2') as a fraction of v_max (0 = (U2) as printed; 1 = dead-beat heading at every speed).
        """
        if k_omega is None:
            k_omega = default_k_omega(profile.v_max, dt)
        return cls(
            k_omega=float(k_omega), v_max=profile.v_max, omega_max=profile.omega_max,
            wheel_radius=profile.wheel_radius, wheel_separation=profile.wheel_separation,
            turn_speed=float(turn_fraction) * profile.v_max,
        )


def unicycle_commands(
    velocities: np.ndarray, headings: np.ndarray, k_omega: float, turn_speed: float = 0.0
) -> tuple[np.ndarray, np.ndarray]:
    """(U1)-(U2): planar commands f (n, 2) and headings (n,) -> unsaturated (v, omega), each (n,).

    `turn_speed` > 0 is the turn floor (U2'): omega = k_omega h_perp . f max(1, turn_speed / |f|),
    i.e. a command slower than `turn_speed` turns the heading as fast as one of that speed in the
    same direction would (v is unchanged). Without it a robot closing on a point at f = g (q - p)
    (a capture move) settles into a spiral: its bearing to q turns at |f| cos(phi) sin(phi) / d
    while (U2) turns its heading at k_omega |f| sin(phi), so once k_omega d < 1 phi holds at
    cos(phi) = k_omega d and d shrinks only as dd/dt = -g k_omega^2 d^3 (k_omega = 1 / (v_max dt),
    g = 10 / s, v_max = 2 m/s, dt = 0.1 s: 0.6 s from 10 to 5 cm, 2.4 s more to 2.5 cm).
    """
    f = np.asarray(velocities, dtype=float).reshape(-1, 2)
    theta = np.asarray(headings, dtype=float).reshape(-1)
    if theta.shape[0] != f.shape[0]:
        raise ValueError(f"{f.shape[0]} velocities but {theta.shape[0]} headings")
    c, s = np.cos(theta), np.sin(theta)
    fx, fy = f[:, 0], f[:, 1]
    v = c * fx + s * fy                       # h . f
    omega = k_omega * ((-s) * fx + c * fy)    # k h_perp . f
    if turn_speed > 0:                        # (U2') the turn floor
        speed = np.sqrt(fx * fx + fy * fy)
        omega = omega * np.maximum(1.0, turn_speed / np.maximum(speed, 1e-300))
    return v, omega


def saturate(
    v: np.ndarray, omega: np.ndarray, v_max: float, omega_max: float
) -> tuple[np.ndarray, np.ndarray]:
    """(U3): scale each robot's (v, omega) by one factor so |v| <= v_max and |omega| <= omega_max.

    The common factor keeps the curvature omega / v (the path) and only slows the robot down.
    """
    v = np.asarray(v, dtype=float)
    omega = np.asarray(omega, dtype=float)
    av, aw = np.abs(v), np.abs(omega)
    scale = np.ones(np.broadcast(v, omega).shape)
    np.minimum(scale, np.divide(v_max, av, out=np.ones_like(scale), where=av > v_max), out=scale)
    np.minimum(scale, np.divide(omega_max, aw, out=np.ones_like(scale), where=aw > omega_max),
               out=scale)
    return v * scale, omega * scale


def wheel_speeds(
    v: np.ndarray, omega: np.ndarray, wheel_radius: float, wheel_separation: float
) -> tuple[np.ndarray, np.ndarray]:
    """(U4): body (v, omega) -> wheel angular speeds (left, right) in rad/s."""
    v = np.asarray(v, dtype=float)
    omega = np.asarray(omega, dtype=float)
    half = 0.5 * wheel_separation * omega
    return (v - half) / wheel_radius, (v + half) / wheel_radius


def body_speeds(
    w_left: np.ndarray, w_right: np.ndarray, wheel_radius: float, wheel_separation: float
) -> tuple[np.ndarray, np.ndarray]:
    """Inverse of (U4): wheel angular speeds -> body (v, omega)."""
    w_left = np.asarray(w_left, dtype=float)
    w_right = np.asarray(w_right, dtype=float)
    v = 0.5 * wheel_radius * (w_right + w_left)
    omega = wheel_radius * (w_right - w_left) / wheel_separation
    return v, omega


def transform(
    velocities: np.ndarray, headings: np.ndarray, params: UnicycleParams
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(U1)-(U4) in one call: returns (v, omega, w_left, w_right), each (n,), after saturation."""
    v, omega = unicycle_commands(velocities, headings, params.k_omega, params.turn_speed)
    v, omega = saturate(v, omega, params.v_max, params.omega_max)
    w_left, w_right = wheel_speeds(v, omega, params.wheel_radius, params.wheel_separation)
    return v, omega, w_left, w_right


def limit_closing(
    v: np.ndarray, omega: np.ndarray, positions: np.ndarray, headings: np.ndarray, *,
    r_body: float, v_max: float, dt: float, margin: float = 0.95, clearance: float = 0.01,
    braking: np.ndarray | None = None, turn_floor: float = 0.25,
    deceleration: float | None = None, yaw_rate: np.ndarray | None = None,
    tree: cKDTree | None = None, wobble: float = 0.0,
) -> tuple[np.ndarray, np.ndarray]:
    """(U5) the paper's collision bound (17), applied to the motion a unicycle really makes.

    The controller bounds the planar command f, but a wheeled robot moves along its heading,
    v h, not along f: its displacement toward a neighbour can exceed f . u_ij dt. So, per
    neighbour j, robot i keeps its worst-case travel toward j within its share of the gap,

        c dt + max(k_i, c^2 / (2 a))  <=  B_i = margin (d_ij - 2 (r_body + clearance)) / 2
                                              - max(0, k_j - margin (d_ij - 2 (r_body + clearance)) / 2)

    (j does the same, so the pair keeps apart). Here c is i's largest closing speed v h(theta) . u_ij
    while its heading sweeps from theta to theta + omega dt (and theta + yaw_rate dt: the wheels lag,
    so the turn it is making now carries on): a robot that turns while it drives can swing its
    velocity toward a neighbour within the period. k_i is the part toward j of i's current stopping
    displacement `braking` (n, 2) m, if given (a robot with mass cannot stop at once: it travels
    about max(k_i, c dt + ...) before it could stop), and c^2 / (2 a), with `deceleration` a, is the
    distance it needs to stop from the new command once the period is over; with
    ``deceleration=None`` that term is left out. The B_i correction gives way to a neighbour whose
    own stopping distance already exceeds its share.

    v is scaled by the limit, omega by no less than `turn_floor` of it: a robot that may not drive
    toward a neighbour must still be able to turn away (scaling omega with v froze pairs face to
    face), but a real robot's footprint wobbles when it spins fast, so the turn is slowed too.
    `clearance` absorbs the wheels' lag. `tree`: a `cKDTree` on `positions` to reuse, if the caller
    has one.

    `wobble` (m, default 0): a wheeled robot that spins does not turn about its footprint exactly;
    its wheels slip and the footprint moves along the heading, either way, at up to `wobble` m/s per
    rad/s of yaw rate (paper-sim robot in pybullet: up to 0.17 m/s while spinning at 10 rad/s,
    docs/physics.md). With `wobble` > 0, c also counts wobble max(|omega|, |yaw_rate|) toward j, so
    a spin in place near a neighbour is slowed like a drive toward it.
    """
    v = np.asarray(v, dtype=float)
    omega = np.asarray(omega, dtype=float)
    positions = np.asarray(positions, dtype=float)
    n = len(v)
    if n < 2:
        return v, omega
    # (x, y columns written out: the same arithmetic as np.linalg.norm / einsum, fewer temporaries)
    coast = np.zeros((n, 2)) if braking is None else np.asarray(braking, dtype=float)
    cx, cy = coast[:, 0], coast[:, 1]
    max_coast = float(np.sqrt(np.max(cx * cx + cy * cy)))
    stop_max = 0.0 if deceleration is None else v_max * v_max / (2.0 * deceleration)
    reach = 2.0 * (r_body + clearance) + 2.0 * (v_max * dt + max(max_coast, stop_max)) + 2.0 * max_coast
    pairs = (cKDTree(positions) if tree is None else tree).query_pairs(reach, output_type="ndarray")
    if len(pairs) == 0:
        return v, omega
    i = np.concatenate([pairs[:, 0], pairs[:, 1]])
    j = np.concatenate([pairs[:, 1], pairs[:, 0]])
    px, py = positions[:, 0], positions[:, 1]
    ox, oy = px[j] - px[i], py[j] - py[i]
    d = np.sqrt(ox * ox + oy * oy)
    d_safe = np.maximum(d, 1e-12)
    ux, uy = ox / d_safe, oy / d_safe
    closing = _worst_closing(v, omega, headings, yaw_rate, dt, i, ux, uy, wobble)
    k_i = np.maximum(cx[i] * ux + cy[i] * uy, 0.0)
    k_j = np.maximum(-(cx[j] * ux + cy[j] * uy), 0.0)
    allowed = _allowed_closing(d, k_i, k_j, r_body + clearance, margin, dt, deceleration)
    ratio = np.where(closing > allowed + 1e-9, allowed / np.maximum(closing, 1e-12), 1.0)
    scale = np.ones(n)
    np.minimum.at(scale, i, ratio)
    return v * scale, omega * np.maximum(scale, turn_floor)


def _worst_closing(v: np.ndarray, omega: np.ndarray, headings: np.ndarray, yaw_rate: np.ndarray | None,
                   dt: float, i: np.ndarray, ux: np.ndarray, uy: np.ndarray, wobble: float = 0.0) -> np.ndarray:
    """(U5) c per pair (i, j): robot i's largest speed toward j (unit vector u_ij) while its heading
    sweeps over the period from theta to theta + omega dt (and theta + yaw_rate dt); with `wobble`,
    plus the footprint's slip along the heading, either way, of wobble times the spin."""
    # heading sweep over the period: [lo, lo + width]; direction of travel is theta (+ pi reversing)
    theta = np.asarray(headings, dtype=float)
    turn_lo = np.minimum(omega, 0.0)
    turn_hi = np.maximum(omega, 0.0)
    if yaw_rate is not None:
        yaw_rate = np.asarray(yaw_rate, dtype=float)
        turn_lo = np.minimum(turn_lo, yaw_rate)
        turn_hi = np.maximum(turn_hi, yaw_rate)
    lo = theta + turn_lo * dt + np.where(v < 0.0, np.pi, 0.0)
    width = (turn_hi - turn_lo) * dt
    alpha = lo[i] - np.arctan2(uy, ux)                  # angle of travel relative to u_ij, at lo
    wi = width[i]
    holds_u = np.mod(-alpha, 2.0 * np.pi) <= wi          # the sweep passes through u_ij itself
    best_cos = np.where(holds_u, 1.0, np.maximum(np.cos(alpha), np.cos(alpha + wi)))
    closing = np.abs(v)[i] * best_cos                    # m/s toward j, worst case over the sweep
    if wobble > 0:
        # the slip goes either way along the heading: the larger |cos| over the sweep
        holds_back = np.mod(np.pi - alpha, 2.0 * np.pi) <= wi
        any_cos = np.where(holds_u | holds_back, 1.0,
                           np.maximum(np.abs(np.cos(alpha)), np.abs(np.cos(alpha + wi))))
        spin = np.maximum(np.abs(omega), 0.0 if yaw_rate is None else np.abs(yaw_rate))
        closing = closing + wobble * spin[i] * any_cos
    return closing


def _allowed_closing(d: np.ndarray, k_i: np.ndarray, k_j: np.ndarray, radius: float, margin: float,
                     dt: float, deceleration: float | None) -> np.ndarray:
    """(U5) the largest closing speed c per pair with c dt + max(k_i, c^2 / (2 a)) <= B_i, B_i the
    pair's share of the gap less what j's stopping distance takes of it (`radius`: r_body + clearance)."""
    share = 0.5 * margin * np.maximum(d - 2.0 * radius, 0.0)
    budget = share - np.maximum(k_j - share, 0.0)
    allowed = (budget - k_i) / dt                         # while c^2 / (2 a) <= k_i
    if deceleration is not None:
        a = float(deceleration)
        quad = a * (np.sqrt(dt * dt + 2.0 * np.maximum(budget, 0.0) / a) - dt)
        allowed = np.where(allowed > np.sqrt(2.0 * a * k_i), quad, allowed)
    return np.maximum(allowed, 0.0)


def limit_acceleration(v: np.ndarray, omega: np.ndarray, v_now: np.ndarray, omega_now: np.ndarray,
                       acceleration: float, half_track: float, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """(U6) speed-ups the tyres can transmit: v may exceed the robot's achieved forward speed `v_now`
    (the same way) by at most `acceleration` dt, and omega its achieved yaw rate `omega_now` by at most
    `acceleration` dt / `half_track` (the wheel rims' share); slowing down, to a stop, is never limited.
    A wheel told to jump to a speed that friction cannot give the body within the period spins on the
    ground, and a spinning wheel pair no longer steers: the heading then leaves the sweep U5 assumed."""
    dv = acceleration * dt
    dw = dv / half_track
    v = np.clip(v, np.minimum(v_now, 0.0) - dv, np.maximum(v_now, 0.0) + dv)
    omega = np.clip(omega, np.minimum(omega_now, 0.0) - dw, np.maximum(omega_now, 0.0) + dw)
    return v, omega


def drive_commands(
    velocities: np.ndarray, headings: np.ndarray, positions: np.ndarray, params: UnicycleParams, *,
    r_body: float, dt: float, safety_limit: bool = True, planar_velocity: np.ndarray | None = None,
    yaw_rate: np.ndarray | None = None, deceleration: float | None = None, tree: cKDTree | None = None,
    wobble: float = 0.0, acceleration: float = 0.0,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Planar commands (n, 2) -> (v, omega, w_left, w_right), each (n,): (U1)-(U3), (U5), (U6), (U4).

    `safety_limit`: apply `limit_closing` (U5) to (v, omega), with the robots' current real planar
    velocity `planar_velocity` (n, 2) m/s (its stopping displacement at `deceleration`, if both are
    given: a robot with mass) and yaw rate `yaw_rate` (n,) rad/s (the turn it is making carries on;
    None: no lag), then recompute the wheel speeds. `tree`: a cKDTree on `positions` to reuse.
    `wobble`: the footprint's slip while spinning, m/s per rad/s (`limit_closing`). `acceleration` > 0
    (m/s^2, with `planar_velocity` and `yaw_rate`): then (U6) `limit_acceleration` on the achieved speeds.
    """
    v, omega, w_left, w_right = transform(velocities, headings, params)
    if not safety_limit:
        return v, omega, w_left, w_right
    planar = None if planar_velocity is None else np.asarray(planar_velocity, dtype=float)
    braking = None
    if planar is not None and deceleration is not None:
        speed = np.linalg.norm(planar, axis=1)
        braking = planar * (speed / (2.0 * deceleration))[:, None]
    v, omega = limit_closing(v, omega, positions, headings, r_body=r_body, v_max=params.v_max, dt=dt,
                             braking=braking, deceleration=deceleration, yaw_rate=yaw_rate, tree=tree,
                             wobble=wobble)
    if acceleration > 0 and planar is not None and yaw_rate is not None:
        theta = np.asarray(headings, dtype=float)
        forward = planar[:, 0] * np.cos(theta) + planar[:, 1] * np.sin(theta)
        v, omega = limit_acceleration(v, omega, forward, np.asarray(yaw_rate, dtype=float), acceleration,
                                      0.5 * params.wheel_separation, dt)
    w_left, w_right = wheel_speeds(v, omega, params.wheel_radius, params.wheel_separation)
    return v, omega, w_left, w_right
