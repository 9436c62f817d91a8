"""The bullet world's engine layer: its options (`BulletSettings`), quiet pybullet I/O, the X
display check for the GUI, and the quaternion arithmetic used to read poses.

Every option is a field with a `rule(...)` range (`swarm_bullet.validation`), so a scenario's
[bullet] table is checked by the same one checker as every other input. The defaults are the
measured ones (docs/physics.md says how each was measured).
"""

from __future__ import annotations

import ctypes
import math
import os
import sys
from contextlib import contextmanager
from dataclasses import dataclass, fields, replace

import numpy as np

from ..budgets import limit
from ..errors import InputError
from ..validation import check_fields, check_keys, rule

try:
    _libc = ctypes.CDLL(None)
except OSError:  # pragma: no cover
    _libc = None


@contextmanager
def redirect_fd(fd: int, target: int | None = None):
    """Send C-level output on file descriptor `fd` (1: stdout, 2: stderr) to the descriptor `target`
    for the block, or nowhere (None)."""
    stream = sys.stdout if fd == 1 else sys.stderr
    try:
        stream.flush()
    except Exception:
        pass
    try:
        saved = os.dup(fd)
    except OSError:
        yield
        return
    sink = os.open(os.devnull, os.O_WRONLY) if target is None else None
    os.dup2(target if sink is None else sink, fd)
    try:
        yield
    finally:
        try:
            stream.flush()
        except Exception:
            pass
        if _libc is not None:
            _libc.fflush(None)
        os.dup2(saved, fd)
        os.close(saved)
        if sink is not None:
            os.close(sink)


def quiet_fd(fd: int):
    """Silence C-level output on file descriptor `fd` (1: stdout, 2: stderr) for the block."""
    return redirect_fd(fd)


def quiet_stdout():
    """Silence C-level stdout (pybullet prints a trace for every URDF_MERGE_FIXED_LINKS load)."""
    return quiet_fd(1)


# pybullet writes "pybullet build time: ..." to stderr when it is imported: noise in every run's output
with quiet_fd(2):
    import pybullet as p

# Collision filter groups: ground, robot bodies (robot-robot contact), wheels and casters, island
# anchors; bits from ISLAND_BIT0 on name the anchor a robot's body belongs to.
GROUND, BODY, GEAR, ANCHOR = 1, 2, 4, 8
ISLAND_BIT0, ISLAND_BITS = 4, 27          # bits 4..30 of pybullet's signed 32-bit masks
ANCHOR_REACH = 5000.0                     # m: an anchor's bounding box spans +-this in x and y
ANCHOR_HALF_HEIGHT = 1000.0               # m, and +-this in z (it falls 5 cm per 0.1 s period)

POLLING = ("physics", "physics-global", "control")


@dataclass(frozen=True)
class BulletSettings:
    """Engine, actuator and contact options of the bullet world (a scenario's [bullet] table)."""

    # The solver makes solver_iterations passes per physics step, so a lower rate needs more of
    # them: below physics_hz x solver_iterations = 1000 passes per simulated second the wheels lag
    # their targets (the Burger's yaw rate on an arc falls short and a stopping robot creeps; the
    # measurements are in docs/physics.md, "The physics rate").
    physics_hz: float = rule(100.0, lo=1.0, hi=100_000.0,
                             help="physics steps per second; dt must be a whole number of them")
    k_omega: float | None = rule(None, lo=0.0, lo_open=True,
                                 help="1/m, the transform's k (None: 1 / (v_max dt))")
    wheel_torque: float = rule(1.5, lo=0.0, lo_open=True, hi=1000.0, help="N m, the wheel motors' limit")
    solver_iterations: int = rule(10, lo=1, hi=1000, help="Bullet's numSolverIterations")
    # Bullet's minimumSolverIslandSize: islands are gathered into batches of at least this many
    # constraints and contact manifolds before the solver runs on them.
    solver_batch: int = rule(1024, lo=1, hi=1_000_000, help="Bullet's minimumSolverIslandSize")
    # Bullet keeps a contact point while its bodies stay within this distance and widens every
    # bounding box by it. pybullet's 0.02 m: 1 mm was 1.2x faster at n = 350, but the Burger's
    # yaw rate on an arc then fell 7% short (a wheel kept fewer ground points), over the 5% bound.
    contact_breaking_threshold: float = rule(0.02, lo=0.0, hi=1.0, help="m, Bullet's contactBreakingThreshold")
    wheel_friction: float = rule(1.0, lo=0.0, hi=10.0, help="lateral friction of the wheels")
    # casters (and bodies) must not drag: 0.5 cost about 5% of the speed in turns
    caster_friction: float = rule(0.0, lo=0.0, hi=10.0, help="friction of the casters and bodies")
    merge_fixed_links: bool = rule(True, help="merge base_link and the casters into the root")
    # Robots per solver island (0: pybullet's own, one island per robot). Bullet scans its whole
    # list of joint-motor constraints once per island and physics step, O(n^2) with one island per
    # robot; an anchor body per group of this many robots joins them into one island. Off by
    # default: 1.7x faster stepping at n = 1000 with random commands, but only 1.07-1.15x on a
    # formation run, and the changed solver order moved trajectories (a dna trial at n = 275 that
    # has no contact without anchors had one with them); docs/physics.md.
    # With several clients (robots_per_client) the groups are made per client.
    island_size: int = rule(0, lo=0, hi=1_000_000, help="robots per solver island (0: one per robot)")
    # Robots per pybullet client (0: one client for all). Each client owns one region of the plane
    # (bullet_regions): Bullet's per-island scan of the joint motors costs (robots per client)^2.
    # Formation runs at n = 350 and 1000 (docs/physics.md): 50 was faster than 100 in four of five
    # A/B runs, and over 50 paired Fig. 5 trials its closest passes were no lower (each inside one client).
    robots_per_client: int = rule(50, lo=0, hi=1_000_000, help="robots per pybullet client (0: one client)")
    # A robot is handed over to the client of its new region once it is this far beyond its own.
    handover_margin: float = rule(0.3, lo=0.0, hi=1000.0, help="m of hysteresis at region borders")
    # Worker processes that run the region clients (bullet_parallel): 1 runs them all in this
    # process. Each client makes the same pybullet calls in either case, so the results are
    # bit-identical; hand-overs go with the period's message, and the poses ghosts need are exchanged
    # between the rounds of the step schedule (bullet_schedule.round_schedule). Off by default: the
    # speed-up needs free cores (docs/physics.md). Not with the GUI (one client, in this process).
    workers: int = rule(1, lo=1, hi=64, help="processes that run the region clients (1: this one)")
    # "physics": every physics step (pairs near enough to touch, by pair queries; everything at the
    # end of the period); "physics-global": one global query every physics step (reference, slow);
    # "control": one global query at the end of each control period (misses short touches).
    contact_polling: str = rule("physics", choices=POLLING, help="when contacts are looked for")
    # Apply the collision bound to the motion the unicycle really makes (diff_drive.limit_closing, U5).
    safety_limit: bool = rule(True, help="apply U5 to the real planar motion")
    # m/s^2 assumed by U5 for stopping distances. Measured (paper-sim, wheels set to 0 from a
    # steady state): 7.4-7.5 straight from 1-2 m/s, 9 from an arc, 4.8 from a fast spin.
    braking_deceleration: float = rule(4.9, lo=0.0, lo_open=True, hi=1000.0, help="m/s^2 assumed by U5")
    # A spinning robot's footprint slips along its heading (paper-sim: up to 0.17 m/s at 10 rad/s);
    # U5 counts that much closing per rad/s of spin (diff_drive.limit_closing). 0 (default): no slip counted.
    spin_wobble: float = rule(0.0, lo=0.0, hi=1.0, help="m/s of footprint slip per rad/s of spin assumed by U5")
    # After U5, a speed-up beyond what the tyres transmit within a period is cut (diff_drive.limit_acceleration,
    # U6): a wheel pair told to jump from rest to 1.6 m/s spins on the ground and stops steering, and its
    # heading leaves the sweep U5 assumed. 0 (default): off.
    accel_limit: float = rule(0.0, lo=0.0, hi=1000.0, help="m/s^2; > 0: cap each period's speed-up (U6)")
    contact_tolerance: float = rule(1e-4, lo=0.0, hi=0.1, help="m; a pair touches at this distance or less")
    # Contact processing threshold of the robot bodies (m): body-body contact points closer than
    # this enter the solver before they touch (speculative contacts). None: 1.5 v_max /
    # physics_hz. Default 0: a positive value made head-on paper-sim robots bounce apart and did
    # not reduce tipping (measured).
    body_contact_threshold: float | None = rule(0.0, lo=0.0, hi=1.0, help="m, speculative contact margin")
    # Robots at rest sleep (Bullet's activation states, `RestSleep`): a robot whose wheel targets
    # were exactly 0 for sleep_after control periods and that stands still (footprint speed and
    # wheel rim speed of its spin read back below sleep_speed) is put to sleep, and woken by any
    # nonzero target, by a robot of another client that could touch it (a ghost does not wake a
    # sleeper), or when something moved it. A sleeping robot costs Bullet about a sixth of an awake
    # one at rest (docs/physics.md, "Sleeping robots at rest"). Off by default.
    sleep_at_rest: bool = rule(False, help="let robots at rest sleep (Bullet's activation states)")
    sleep_after: int = rule(3, lo=1, hi=1_000_000, help="control periods of zero wheel targets before a robot sleeps")
    sleep_speed: float = rule(0.005, lo=0.0, lo_open=True, hi=1.0, help="m/s; a robot slower than this stands still")


SETTING_NAMES = tuple(f.name for f in fields(BulletSettings))


@dataclass(frozen=True)
class BulletOptions(BulletSettings):
    """The scenario's [bullet] table (worlds.WORLDS["bullet"].options): the engine settings, and the GUI."""

    gui: bool = rule(False, help="open pybullet's window (needs a display)")


def connect_direct() -> int:
    """A new pybullet client in DIRECT mode without its software renderer (-1 if none could be made).

    pybullet's DIRECT clients convert every collision shape into visual data for their built-in
    software renderer (TinyRenderer), used only by ``getCameraImage``, which this world never
    calls; that conversion is most of a robot's ``loadURDF`` (docs/physics.md, "Loading"). Unloading
    the renderer plugin leaves the physics as it is (the golden scenarios reproduce bit for bit).
    """
    with quiet_stdout():      # connect() prints pybullet's build time to stdout
        cid = p.connect(p.DIRECT)
        if cid >= 0:
            renderer = p.loadPlugin("tinyRendererPlugin", physicsClientId=cid)   # its id, already loaded
            if renderer >= 0:
                p.unloadPlugin(renderer, physicsClientId=cid)
    return cid


# DIRECT clients that closed worlds left, each emptied by resetSimulation, for the next world of
# this process. Making a client is slow (pybullet allocates and fills about 25 MB of pools per
# client, fresh pages from the kernel; timings in docs/physics.md, "Loading") and an idle one keeps
# that memory, so at most IDLE_CLIENTS are kept: enough for the small worlds, where a connect costs
# most per robot.
IDLE_CLIENTS = 4
_idle: list[int] = []


def open_direct() -> tuple[int, bool]:
    """(a DIRECT client, whether it is known to be empty): an idle client a closed world left
    (`release_direct`), else a new one (`connect_direct`; -1 if none could be made).

    An idle client is taken only while it is still connected and holds no body: code that calls
    pybullet without a client id talks to client 0, which may be an idle one; such a client is left
    to that code and dropped from the idle list.
    """
    while _idle:
        cid = _idle.pop()
        try:
            if p.isConnected(physicsClientId=cid) and p.getNumBodies(physicsClientId=cid) == 0:
                return cid, True
        except p.error:
            pass
    cid = connect_direct()
    return cid, cid >= 0


def release_direct(cid: int) -> None:
    """Hand a world's DIRECT client back: emptied (resetSimulation) and kept for the next world,
    up to IDLE_CLIENTS of them, else disconnected. The next world sets gravity and every engine
    parameter it uses again (`BulletWorld._setup_engine`), as after any reset."""
    try:
        if len(_idle) < IDLE_CLIENTS and cid not in _idle and p.isConnected(physicsClientId=cid):
            p.resetSimulation(physicsClientId=cid)
            _idle.append(cid)
        else:
            p.disconnect(physicsClientId=cid)
    except p.error:
        pass


def close_idle_clients() -> None:
    """Disconnect every idle client (`release_direct`), releasing their memory."""
    while _idle:
        cid = _idle.pop()
        try:
            p.disconnect(physicsClientId=cid)
        except p.error:
            pass


def physics_substeps(physics_hz: float, dt: float, where: str = "bullet.physics_hz") -> int:
    """Physics steps per control period: dt must be a whole number of them, and at most
    budgets.limit("max_physics_steps_per_period")."""
    if not (physics_hz > 0 and math.isfinite(physics_hz)):
        raise InputError(f"{where} must be a positive number, got {physics_hz!r}")
    substeps = round(dt * physics_hz)
    cap = limit("max_physics_steps_per_period")
    if substeps > cap:
        raise InputError(f"{where} = {physics_hz:g} gives {substeps} physics steps per control period "
                         f"of {dt:g} s, above the limit of {cap} (max_physics_steps_per_period); lower "
                         f"it, or raise SWARM_BULLET_MAX_PHYSICS_STEPS_PER_PERIOD")
    if substeps < 1 or abs(substeps / physics_hz - dt) > 1e-9 * max(1.0, dt):
        raise InputError(f"{where}: dt ({dt} s) must be a whole number of physics steps of "
                         f"1/{physics_hz:g} s")
    return substeps


def island_groups(n: int, island_size: int) -> np.ndarray:
    """The island anchor (0, 1, ...) of each of n robots, in index blocks; -1 for all: no anchors."""
    if island_size <= 0 or n <= 1:
        return np.full(n, -1, dtype=int)
    size = max(island_size, -(-n // ISLAND_BITS))     # at most ISLAND_BITS anchors
    return np.arange(n) // size


def add_island_anchor(cid: int, group: int) -> tuple[int, int]:
    """A contact-free body that joins the robots of `group` into one Bullet simulation island.

    Bullet merges two dynamic objects into one island when their bounding boxes overlap in the
    broadphase and their collision filters accept each other; nothing has to touch. The anchor is
    two thin, very tall boxes ANCHOR_REACH away on either side, so its bounding box covers the
    arena, and its filter accepts only the bodies of its own group: it overlaps them all and
    touches nothing, the ground included, so it adds no row to the solver. It falls freely under
    gravity; `hold_anchors` puts it back every control period. Returns (body id, the group's bit).
    """
    bit = 1 << (ISLAND_BIT0 + group)
    half = [0.5, 0.5, ANCHOR_HALF_HEIGHT]
    shape = p.createCollisionShapeArray(
        [p.GEOM_BOX, p.GEOM_BOX], halfExtents=[half, half],
        collisionFramePositions=[[ANCHOR_REACH, ANCHOR_REACH, 0.0], [-ANCHOR_REACH, -ANCHOR_REACH, 0.0]],
        physicsClientId=cid)
    body = p.createMultiBody(1.0, shape, basePosition=[0.0, 0.0, 0.0], physicsClientId=cid)
    p.setCollisionFilterGroupMask(body, -1, ANCHOR, bit, physicsClientId=cid)
    return body, bit


def hold_anchors(cid: int, anchors: list[int]) -> None:
    """Put the island anchors back at the origin, at rest (they fall freely in between)."""
    for body in anchors:
        p.resetBasePositionAndOrientation(body, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0, 1.0), physicsClientId=cid)
        p.resetBaseVelocity(body, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), physicsClientId=cid)


def make_settings(settings: BulletSettings | None, options: dict, src: str = "bullet world") -> BulletSettings:
    """`settings` (or the defaults) with `options` (BulletSettings field names) on top, checked."""
    check_keys("bullet.", options, SETTING_NAMES, src)
    out = replace(settings or BulletSettings(), **options)
    check_fields(out, src, where="bullet.")
    return out


@contextmanager
def open_display():
    """Hold a connection to the X display while pybullet's GUI connects (Linux).

    Raises InputError unless the display can be opened: pybullet's GUI would end the whole
    process ("cannot connect to X server") instead of raising. The connection stays open until
    the GUI has its own: an X server with no clients left resets, and refuses connections for a
    moment while it does (Xvfb, as started by xvfb-run, does).
    """
    if not sys.platform.startswith("linux"):
        yield
        return
    display = os.environ.get("DISPLAY")
    if not display:
        raise InputError("gui=True needs a display (DISPLAY is not set); run headless, or under "
                         "Xvfb: xvfb-run -a swarm-bullet ... --gui")
    import ctypes.util

    name = ctypes.util.find_library("X11")
    if name is None:
        raise InputError("gui=True needs libX11 (not found); run headless")
    x11 = ctypes.CDLL(name)
    x11.XOpenDisplay.restype = ctypes.c_void_p
    x11.XOpenDisplay.argtypes = [ctypes.c_char_p]
    x11.XCloseDisplay.argtypes = [ctypes.c_void_p]
    handle = x11.XOpenDisplay(display.encode())
    if not handle:
        raise InputError(f"gui=True: cannot open the X display {display!r}; run headless")
    try:
        yield
    finally:
        x11.XCloseDisplay(handle)


def inertial_frame(cid: int, body: int) -> tuple[tuple, tuple, float]:
    """(root inertial position, its orientation, top of the root's box) of a robot spawned with its
    footprint at z = 0 (the top of the root's box is then the body's top)."""
    info = p.getDynamicsInfo(body, -1, physicsClientId=cid)
    return info[3], info[4], float(p.getAABB(body, -1, physicsClientId=cid)[1][2])


def yaw_quaternions(headings: np.ndarray) -> np.ndarray:
    half = 0.5 * np.asarray(headings, dtype=float)
    q = np.zeros((half.size, 4))
    q[:, 2] = np.sin(half)
    q[:, 3] = np.cos(half)
    return q


def quat_mul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Hamilton product of (..., 4) quaternions stored (x, y, z, w) as pybullet does."""
    ax, ay, az, aw = np.moveaxis(a, -1, 0)
    bx, by, bz, bw = np.moveaxis(b, -1, 0)
    return np.stack([
        aw * bx + ax * bw + ay * bz - az * by,
        aw * by - ax * bz + ay * bw + az * bx,
        aw * bz + ax * by - ay * bx + az * bw,
        aw * bw - ax * bx - ay * by - az * bz,
    ], axis=-1)


def quat_rotate(q: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Rotate vectors v ((n, 3) or (3,)) by unit quaternions q (n, 4), (x, y, z, w) order."""
    x, y, z, w = q[:, 0], q[:, 1], q[:, 2], q[:, 3]
    v = np.asarray(v, dtype=float)
    if v.ndim == 1:        # one vector for all: scalars (the same arithmetic, fewer temporaries)
        vx, vy, vz = float(v[0]), float(v[1]), float(v[2])
    else:
        v = np.broadcast_to(v, (q.shape[0], 3))
        vx, vy, vz = v[:, 0], v[:, 1], v[:, 2]
    tx = 2.0 * (y * vz - z * vy)
    ty = 2.0 * (z * vx - x * vz)
    tz = 2.0 * (x * vy - y * vx)
    out = np.empty((q.shape[0], 3))
    out[:, 0] = vx + w * tx + (y * tz - z * ty)
    out[:, 1] = vy + w * ty + (z * tx - x * tz)
    out[:, 2] = vz + w * tz + (x * ty - y * tx)
    return out


def yaw(q: np.ndarray) -> np.ndarray:
    x, y, z, w = q[:, 0], q[:, 1], q[:, 2], q[:, 3]
    return np.arctan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))


class RestSleep:
    """Which robots sleep (``[bullet] sleep_at_rest``): Bullet's activation states, driven by the world.

    Bullet puts a multibody to sleep by itself only when it may sleep (``ENABLE_SLEEPING``) and its
    "motion" (the sum of the squares of its base's six velocity components and its joint speeds) stayed
    below its ``sleepThreshold`` for 2 s; that would stop a slow robot that still has a command, so our
    robots may sleep only while this class has put them to sleep. Each control period `update` takes
    the period's wheel targets and the state read back, and returns the robots to wake and those to
    put to sleep; `set_activation` makes the calls (one ``changeDynamics`` per robot that changes).

    A robot sleeps once its wheel targets were exactly 0 for ``after`` periods (this one included),
    it stands still (footprint speed and the rim speed of its spin, |omega| b / 2, below ``speed``)
    and it touched nobody in the last period. It is woken by a nonzero target, when its pose changed
    while it slept (something pushed it: Bullet unites the island of an awake robot whose bounding box
    overlaps a sleeper's with the sleeper's, so the sleeper is simulated), and while a robot of
    another client that is awake could touch it within the period (a candidate contact pair across
    clients): the awake robot is a ghost in the sleeper's client, and a ghost is static, so it would
    neither wake the sleeper nor be seen touching it there. A woken robot has its first physics step
    of the period still asleep (Bullet activates its colliders at the end of that step): measured,
    one physics step of latency (docs/physics.md).
    """

    def __init__(self, n: int, after: int, speed: float, profile) -> None:
        self.after, self.speed = int(after), float(speed)
        self.half_track = 0.5 * profile.wheel_separation
        # Bullet's sleepThreshold for a sleeper: 4 x the most motion a robot still by `speed` can have
        # (footprint, yaw rate 2 speed / b, both wheels at 2 speed / r), so that it stays asleep
        # until something moves it
        s, b, r = self.speed, profile.wheel_separation, profile.wheel_radius
        self.threshold = 4.0 * (s * s + (2.0 * s / b) ** 2 + 2.0 * (2.0 * s / r) ** 2)
        self.quiet = np.zeros(n, dtype=int)       # periods in a row with zero wheel targets
        self.asleep = np.zeros(n, dtype=bool)
        self.since = np.zeros(n, dtype=int)       # periods asleep before this one
        self.rest = np.zeros((n, 3))              # the poses (centre of mass) after the last period
        self.slept = 0                            # robot-periods asleep

    def forget(self, robots: np.ndarray) -> None:
        """``robots`` have new bodies (handed over to another client): awake, not yet quiet."""
        self.asleep[robots] = False
        self.quiet[robots] = 0
        self.since[robots] = 0

    def update(self, zero: np.ndarray, foot: np.ndarray, yaw_rate: np.ndarray, touching: np.ndarray,
               cross: tuple[np.ndarray, np.ndarray], com: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(robots to wake, robots to put to sleep) this period. ``zero``: wheel targets exactly 0;
        ``foot``, ``yaw_rate``: footprint velocity (n, >= 2) and yaw rate read back; ``touching``: in a
        contact last period; ``cross``: (i, j) candidate contact pairs across clients; ``com``: the
        poses (centre of mass, (n, 3)) now."""
        self.quiet = np.where(zero, self.quiet + 1, 0)
        moved = self.asleep & (self.since >= 1) & np.any(com != self.rest, axis=1)
        speed = np.hypot(foot[:, 0], foot[:, 1])
        still = (speed < self.speed) & (np.abs(yaw_rate) * self.half_track < self.speed)
        asleep = (self.asleep & zero & ~moved) | (
            ~self.asleep & (self.quiet >= self.after) & still & ~touching)
        i, j = cross
        while len(i):       # no sleeper beside an awake robot of another client (a chain wakes in turn)
            woken = np.concatenate([i[asleep[i] & ~asleep[j]], j[asleep[j] & ~asleep[i]]])
            if len(woken) == 0:
                break
            asleep[woken] = False
        wake, sleep = np.flatnonzero(self.asleep & ~asleep), np.flatnonzero(~self.asleep & asleep)
        self.since = np.where(asleep & self.asleep, self.since + 1, 0)
        self.asleep = asleep
        self.rest = com.copy()
        self.slept += int(asleep.sum())
        return wake, sleep


WAKE = p.ACTIVATION_STATE_WAKE_UP | p.ACTIVATION_STATE_DISABLE_SLEEPING
SLEEP = p.ACTIVATION_STATE_ENABLE_SLEEPING | p.ACTIVATION_STATE_SLEEP


def set_activation(calls, threshold: float) -> None:
    """Wake (True) or put to sleep (False) each (client, body, wake) of ``calls``, in that order; a
    sleeper may sleep (Bullet's ``canSleep``) with ``threshold`` as its sleepThreshold, a woken robot
    may not sleep by itself."""
    for cid, body, wake in calls:
        if wake:
            p.changeDynamics(body, -1, activationState=WAKE, physicsClientId=cid)
        else:
            p.changeDynamics(body, -1, activationState=SLEEP, sleepThreshold=threshold, physicsClientId=cid)
