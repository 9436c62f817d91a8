"""The pybullet world: n wheeled TurtleBot3-like robots on a plane (implements `World`).

Each control period ``dt`` the planar commands go through the unicycle transform
(`swarm_bullet.diff_drive`, eqs. (U1)-(U4), using the heading read from pybullet), the wheel speeds
are sent as velocity motors with a torque limit, and ``round(dt * physics_hz)`` fixed physics
steps are run. Poses are then read back from pybullet; the reported position is the robot's
``base_footprint`` (on the ground, midway between the wheels: the turning centre and the centre
of its footprint circle), not the centre of mass that pybullet returns. Contact sensing is in
`bullet_contacts`, the options (`BulletSettings`) in `bullet_engine`.

With more than ``robots_per_client`` robots the world runs several pybullet clients, each owning
one region of the plane (`bullet_regions`): robots are handed over between them at region borders
with their full state, and contacts across a border are seen (and felt) through ghost bodies.

Engine set-up (each measured with ``benchmarks/physics_speed.py``; docs/physics.md has the
figures and the profile behind them):

- 100 Hz physics and 10 solver iterations (pybullet's defaults are 240 Hz and 50).
- no cone friction; ``solver_batch`` (Bullet's minimumSolverIslandSize) 1024.
- one pybullet client per ``robots_per_client`` robots (50): Bullet scans its whole list of joint
  motors once per island and physics step, and each robot is an island of its own, a cost of
  order (robots per client)^2.
- each control period, every client takes as many physics steps in a row as its ghosts allow (the
  CPU caches; `bullet_schedule.step_schedule`); optional worker processes run the clients in parallel
  (``workers``, `bullet_parallel`), with the same results bit for bit.
- DIRECT clients without pybullet's software renderer (`bullet_engine.connect_direct`), and a closed
  world's clients emptied and kept for the next world, up to `bullet_engine.IDLE_CLIENTS`
  (`release_direct`): the renderer and new clients were most of the loading (docs/physics.md).
- optional, off by default: island anchors (``island_size`` robots per Bullet island in each client,
  `bullet_engine.add_island_anchor`), sleeping robots at rest (``sleep_at_rest``, `RestSleep`), and
  a cap on speed-ups (``accel_limit``: U6, `swarm_bullet.diff_drive.limit_acceleration`).
- ``contactProcessingThreshold=0`` on every link (a positive one made head-on robots bounce apart).
- implicit cylinders (``URDF_USE_IMPLICIT_CYLINDER``), not pybullet's faceted hull (3% speed bias).
- merged fixed links: base_footprint, base_link and the casters become one compound root.
- collision filtering: wheels and casters touch only the ground, bodies touch bodies (and a tipped
  body the ground).
- no linear or angular damping, frictionless casters and bodies, wheel friction 1.

Pitfall: in pybullet 3.2.7, a ``changeDynamics`` call that also sets ``maxJointVelocity``
silently ignores its other arguments, so it is a call of its own here.
"""

from __future__ import annotations

import math
import os
from itertools import chain

import numpy as np
from scipy.spatial import cKDTree

from ..errors import InputError
from ..robots import RobotProfile
from ..diff_drive import UnicycleParams, drive_commands
from .base import Contact
from .bullet_contacts import ContactSensing
from .bullet_regions import REBALANCE, GhostPool, RegionGrid, capture_state, client_count, ghost_shape, restore_state
from .bullet_engine import (
    ANCHOR,
    BODY,
    GEAR,
    GROUND,
    BulletSettings,
    RestSleep,
    add_island_anchor,
    open_direct,
    release_direct,
    hold_anchors,
    inertial_frame,
    island_groups,
    make_settings,
    open_display,
    p,
    physics_substeps,
    quat_mul,
    quat_rotate,
    quiet_stdout,
    set_activation,
    yaw,
    yaw_quaternions,
)

__all__ = ["BulletSettings", "BulletWorld"]

_chain = chain.from_iterable


class BulletWorld(ContactSensing):
    """n wheeled robots of one `RobotProfile` in pybullet; see the module docstring.

    Public API (beyond the `World` protocol): ``last_commands`` (the (v, omega) actually sent,
    after saturation), ``body_velocities()`` (achieved forward speed and yaw rate read from
    pybullet), ``tilts()`` (angle between each robot's up axis and the vertical),
    ``freeze(mask)`` (frozen robots are held still by their wheel motors), ``step_wheels``
    (drive by wheel speeds directly, for tests and tuning), ``heights()``, ``k_omega``,
    ``client`` (the first pybullet client's id: the only one up to ``robots_per_client`` robots),
    ``asleep()`` (the robots put to sleep, ``sleep_at_rest``).

    Options: ``settings`` (a `BulletSettings`) and/or its fields as keywords (``physics_hz=100``,
    ``k_omega=None`` (the transform's default 1 / (v_max dt), see `swarm_bullet.diff_drive`),
    ``wheel_torque=1.5``, ...): a scenario's [bullet] table. ``seed`` only seeds the actuator
    noise: nothing else in this world is random, and the same inputs give the same poses bit for
    bit. Every `reset` rebuilds the simulation from scratch.
    """

    senses_contacts = True
    can_freeze = True
    has_gui = True

    def __new__(cls, *args, gui: bool = False, settings: BulletSettings | None = None, **options):
        # workers > 1: the region clients run in worker processes (bullet_parallel)
        workers = options.get("workers", settings.workers if settings is not None else 1)
        if cls is BulletWorld and not gui and isinstance(workers, int) and workers > 1:
            from .bullet_parallel import ParallelBulletWorld

            cls = ParallelBulletWorld
        return super().__new__(cls)

    def __init__(
        self,
        profile: RobotProfile,
        dt: float = 0.1,
        *,
        gui: bool = False,
        seed: int = 0,
        actuator_noise: float = 0.0,
        settings: BulletSettings | None = None,
        **options,
    ) -> None:
        if not (dt > 0 and math.isfinite(dt)):
            raise InputError(f"dt must be a positive number of seconds, got {dt!r}")
        self.settings = make_settings(settings, options)
        physics_hz = self.settings.physics_hz
        substeps = physics_substeps(physics_hz, dt)
        self.profile = profile
        self.dt = float(dt)
        self.physics_hz = float(physics_hz)
        self.substeps = int(substeps)
        self.wheel_torque = float(self.settings.wheel_torque)
        self.seed = int(seed)
        # actuator noise: each wheel speed is realised as w (1 + e), e ~ N(0, sigma), drawn from the seed
        if not (actuator_noise >= 0 and math.isfinite(actuator_noise)):
            raise InputError(f"actuator_noise must be >= 0, got {actuator_noise!r}")
        self.actuator_noise = float(actuator_noise)
        self._noise_rng = np.random.default_rng([self.seed, 0xAC7])
        self.params = UnicycleParams.from_profile(profile, self.dt, self.settings.k_omega)
        self.k_omega = self.params.k_omega
        bt = self.settings.body_contact_threshold
        self._body_threshold = float(1.5 * profile.v_max / physics_hz if bt is None else bt)
        self._urdf = str(profile.urdf_path(gui))
        if not os.path.isfile(self._urdf):
            raise InputError(f"robot profile {profile.name!r}: URDF {self._urdf} not found")

        self.gui = bool(gui)
        if gui:
            with open_display(), quiet_stdout():   # the GUI prints its OpenGL set-up
                self.client = p.connect(p.GUI)
            if self.client >= 0:
                # a clean view: no side panels; the camera is framed on the robots at reset
                p.configureDebugVisualizer(p.COV_ENABLE_GUI, 0, physicsClientId=self.client)
            empty = False
        else:
            self.client, empty = open_direct()
        if self.client < 0:
            raise RuntimeError("could not connect to pybullet")
        self._closed = False
        self._cids = [self.client]             # one pybullet client per region (bullet_regions)
        self._empty = {self.client} if empty else set()   # clients known to hold nothing yet
        self._clear_state()

    def _clear_state(self) -> None:
        """The per-robot and per-client state of an empty world."""
        self._planes: list[int] = []
        self._grid: RegionGrid | None = None
        self._owner = np.zeros(0, dtype=int)   # the client (index into _cids) of each robot
        self._members: list[np.ndarray] = []   # robot indices of each client
        self._member_bodies: list[list[int]] = []
        self._ghosts: list[GhostPool] = []
        self._anchor_bits: list[list[int]] = []
        self._handovers = 0
        self._rebalances = 0
        self._n = 0
        self._bodies = np.zeros(0, dtype=int)  # each robot's body id in its own client
        self._index_of: list[np.ndarray] = []  # per client: body id -> robot index (-1: none)
        self._wheel_idx: list[int] = []
        self._steps = 0
        self._pos = np.zeros((0, 2))
        self._head = np.zeros(0)
        self._quat = np.zeros((0, 4))
        self._com_pos = np.zeros((0, 3))
        self._com_quat = np.zeros((0, 4))
        self._frozen = np.zeros(0, dtype=bool)
        self._last_v = np.zeros(0)
        self._last_omega = np.zeros(0)
        self._contacts: list[Contact] = []
        self._local_inertial_pos = np.zeros(3)
        self._local_inertial_inv = np.array([0.0, 0.0, 0.0, 1.0])
        self._local_inertial_rotated = False
        self._local_inertial_offset = False
        self._body_list: list[int] = []
        self._foot = np.zeros((0, 3))
        self._tree: cKDTree | None = None      # k-d tree on _pos (built when first needed)
        self._sent = (np.zeros(0), np.zeros(0))  # wheel targets last sent to pybullet
        self._body_top = 0.0                   # height of the body's top above the footprint
        self._anchors: list[list[int]] = []    # per client: island anchors (bullet_engine.add_island_anchor)
        self._links: dict[str, int] = {}       # link name -> link index of the robot URDF
        self._sleep: RestSleep | None = None    # sleeping robots at rest (sleep_at_rest)
        self._vel = None                       # (footprint velocities, angular velocities) read this period
        self._pairs = None                     # this period's candidate contact pairs (bullet_contacts)

    # ------------------------------------------------------------------ setup
    def _setup_engine(self, cid: int) -> int:
        """Empty client ``cid``: gravity, the engine settings and the ground plane (returned)."""
        if cid in self._empty:      # new, or emptied when a world released it: nothing to reset
            self._empty.discard(cid)
        else:
            p.resetSimulation(physicsClientId=cid)
        p.setGravity(0, 0, -9.81, physicsClientId=cid)
        p.setPhysicsEngineParameter(
            fixedTimeStep=1.0 / self.physics_hz,
            numSubSteps=0,
            numSolverIterations=self.settings.solver_iterations,
            enableConeFriction=0,
            minimumSolverIslandSize=self.settings.solver_batch,
            deterministicOverlappingPairs=1,
            contactBreakingThreshold=self.settings.contact_breaking_threshold,
            physicsClientId=cid,
        )
        plane_shape = p.createCollisionShape(p.GEOM_PLANE, physicsClientId=cid)
        plane = p.createMultiBody(0, plane_shape, physicsClientId=cid)
        p.changeDynamics(plane, -1, lateralFriction=1.0, contactProcessingThreshold=0.0,
                         physicsClientId=cid)
        p.setCollisionFilterGroupMask(plane, -1, GROUND, GEAR | BODY, physicsClientId=cid)
        return plane

    def _load_robot(self, cid: int, x: float, y: float, quat) -> int:
        flags = p.URDF_USE_IMPLICIT_CYLINDER | p.URDF_USE_INERTIA_FROM_FILE
        if not self.gui:     # nothing is drawn headless: skip parsing and loading the visual shapes
            flags |= p.URDF_IGNORE_VISUAL_SHAPES
        if self.settings.merge_fixed_links:
            flags |= p.URDF_MERGE_FIXED_LINKS
        return p.loadURDF(self._urdf, basePosition=(x, y, 0.0), baseOrientation=quat,
                          flags=flags, physicsClientId=cid)

    def _configure_robot(self, cid: int, body: int, island_bit: int = 0) -> None:
        """Friction, damping, collision filters and wheel motors (target 0) of one robot;
        `island_bit`: its anchor's bit."""
        s = self.settings
        links = self._links
        body_group, body_mask = BODY | island_bit, BODY | GROUND | (ANCHOR if island_bit else 0)
        p.changeDynamics(body, -1, linearDamping=0.0, angularDamping=0.0, physicsClientId=cid)
        for name, link in links.items():
            role = self.profile.link_role(name)
            if role == "wheel":
                p.changeDynamics(body, link, lateralFriction=s.wheel_friction,
                                 spinningFriction=0.0, rollingFriction=0.0,
                                 contactProcessingThreshold=0.0, jointDamping=0.0,
                                 physicsClientId=cid)
                # Separate call: pybullet 3.2.7 drops the other arguments of a changeDynamics
                # call that also sets maxJointVelocity (measured). The default cap is 100 rad/s.
                p.changeDynamics(body, link, maxJointVelocity=1000.0, physicsClientId=cid)
                p.setCollisionFilterGroupMask(body, link, GEAR, GROUND, physicsClientId=cid)
            elif role == "caster":
                p.changeDynamics(body, link, lateralFriction=s.caster_friction,
                                 spinningFriction=0.0, rollingFriction=0.0,
                                 contactProcessingThreshold=0.0, physicsClientId=cid)
                p.setCollisionFilterGroupMask(body, link, GEAR, GROUND, physicsClientId=cid)
            elif role == "body":
                p.changeDynamics(body, link, lateralFriction=s.caster_friction,
                                 contactProcessingThreshold=self._body_threshold,
                                 physicsClientId=cid)
                p.setCollisionFilterGroupMask(body, link, body_group, body_mask, physicsClientId=cid)
        if self.settings.merge_fixed_links:
            # base_footprint + base_link + casters are one compound root: it must touch other
            # bodies and (through the casters) the ground. Friction 0: casters must not drag.
            p.changeDynamics(body, -1, lateralFriction=s.caster_friction,
                             spinningFriction=0.0, rollingFriction=0.0,
                             contactProcessingThreshold=self._body_threshold,
                             physicsClientId=cid)
            p.setCollisionFilterGroupMask(body, -1, body_group, body_mask, physicsClientId=cid)
        p.setJointMotorControlArray(body, self._wheel_idx, p.VELOCITY_CONTROL, targetVelocities=[0.0, 0.0],
                                    forces=[self.wheel_torque] * 2, physicsClientId=cid)

    def _link_map(self, cid: int, body: int) -> dict[str, int]:
        links = {}
        for j in range(p.getNumJoints(body, physicsClientId=cid)):
            info = p.getJointInfo(body, j, physicsClientId=cid)
            links[info[12].decode()] = j
            links["joint:" + info[1].decode()] = j
        return links

    def _use_clients(self, k: int) -> None:
        """Open (or release) DIRECT clients so that there are k; client 0 is the first one."""
        while len(self._cids) < k:
            cid, empty = open_direct()
            if cid < 0:
                raise RuntimeError("could not connect to pybullet")
            self._cids.append(cid)
            if empty:
                self._empty.add(cid)
        while len(self._cids) > k:
            cid = self._cids.pop()
            self._empty.discard(cid)
            release_direct(cid)

    @staticmethod
    def _checked_start(positions, headings) -> tuple[np.ndarray, np.ndarray]:
        pos = np.asarray(positions, dtype=float)
        head = np.asarray(headings, dtype=float).reshape(-1)
        if pos.ndim != 2 or pos.shape[1] != 2 or pos.shape[0] != head.shape[0]:
            raise InputError(f"reset needs positions (n, 2) and headings (n,), got "
                             f"{pos.shape} and {head.shape}")
        if not (np.all(np.isfinite(pos)) and np.all(np.isfinite(head))):
            raise InputError("reset positions and headings must be finite")
        return pos, head

    def reset(self, positions: np.ndarray, headings: np.ndarray) -> None:
        """Remove everything and spawn one robot per row of ``positions`` at ``headings``."""
        self._check_open()
        pos, head = self._checked_start(positions, headings)
        n = pos.shape[0]
        k = 1 if self.gui else client_count(n, self.settings.robots_per_client)
        self._use_clients(k)
        self._planes = [self._setup_engine(cid) for cid in self._cids]
        self._grid = RegionGrid(pos, k) if k > 1 else None
        owner = self._grid.region(pos) if k > 1 else np.zeros(n, dtype=int)
        quats = yaw_quaternions(head)
        bodies = np.empty(n, dtype=int)
        if self.gui:   # no drawing while loading (much faster with many robots)
            p.configureDebugVisualizer(p.COV_ENABLE_RENDERING, 0, physicsClientId=self.client)
        cids = self._cids
        with quiet_stdout():
            for i in range(n):
                bodies[i] = self._load_robot(cids[owner[i]], pos[i, 0], pos[i, 1], quats[i])
        self._bodies = bodies
        self._owner = owner
        self._n = n
        self._handovers = 0
        self._rebalances = 0
        self._anchors = [[] for _ in cids]
        self._anchor_bits = [[] for _ in cids]
        self._ghosts = []
        if n:
            first = cids[owner[0]]
            self._take_links(first, int(bodies[0]))
            for c, cid in enumerate(cids):
                self._anchors[c], self._anchor_bits[c] = self._configure_client(
                    cid, bodies[np.flatnonzero(owner == c)].tolist())
            self._set_inertial(*inertial_frame(first, int(bodies[0])))
            if k > 1:
                self._ghosts = [GhostPool(cid, ghost_shape(first, int(bodies[0]), cid)) for cid in cids]
        else:
            self._body_top = 0.0
        self._update_members()
        self._steps = 0
        self._frozen = np.zeros(n, dtype=bool)
        self._last_v = np.zeros(n)
        self._last_omega = np.zeros(n)
        self._contacts = []
        self._sent = (np.zeros(n), np.zeros(n))   # reset() set every wheel target to 0
        self._start_sleep(n)
        self._read_poses()
        if self.gui:
            self._frame_camera(pos)
            p.configureDebugVisualizer(p.COV_ENABLE_RENDERING, 1, physicsClientId=self.client)

    def _start_sleep(self, n: int) -> None:
        s = self.settings
        self._sleep = RestSleep(n, s.sleep_after, s.sleep_speed, self.profile) if s.sleep_at_rest else None

    def asleep(self) -> np.ndarray:
        """Which robots this world has put to sleep (``sleep_at_rest``; all False without it)."""
        return np.zeros(self._n, dtype=bool) if self._sleep is None else self._sleep.asleep.copy()

    def _take_links(self, cid: int, body: int) -> None:
        """The wheel joints' indices and the link map, read off one loaded robot."""
        links = self._link_map(cid, body)
        try:
            self._wheel_idx = [links["joint:" + j] for j in self.profile.wheel_joints]
        except KeyError as exc:
            raise InputError(f"{self._urdf}: joint {exc} not found") from None
        self._links = {k: v for k, v in links.items() if not k.startswith("joint:")}

    def _configure_client(self, cid: int, bodies: list[int]) -> tuple[list[int], list[int]]:
        """Island anchors for a client's robots ``bodies``, then each robot's dynamics;
        returns (anchor bodies, their collision bits)."""
        groups = island_groups(len(bodies), self.settings.island_size)
        made = [add_island_anchor(cid, g) for g in range(int(groups.max(initial=-1)) + 1)]
        bits = [bit for _, bit in made]
        for b, g in zip(bodies, groups.tolist()):
            self._configure_robot(cid, b, bits[g] if g >= 0 else 0)
        return [body for body, _ in made], bits

    def _set_inertial(self, local_pos, local_quat, body_top: float) -> None:
        """The root's inertial frame in the base frame (pybullet reports the COM pose) and the body's top
        (as `inertial_frame` reads them off one robot)."""
        self._local_inertial_pos = np.asarray(local_pos, dtype=float)
        lq = np.asarray(local_quat, dtype=float)
        self._local_inertial_inv = np.array([-lq[0], -lq[1], -lq[2], lq[3]])
        self._body_top = float(body_top)
        self._local_inertial_rotated = not np.allclose(self._local_inertial_inv, [0, 0, 0, 1],
                                                       rtol=0.0, atol=1e-15)
        self._local_inertial_offset = bool(np.any(self._local_inertial_pos != 0.0))

    def _frame_camera(self, pos: np.ndarray) -> None:
        """GUI: look straight down on the box around ``pos`` (plus a margin), all of it in view."""
        if len(pos):
            lo, hi = pos.min(axis=0), pos.max(axis=0)
        else:
            lo = hi = np.zeros(2)
        centre = 0.5 * (lo + hi)
        margin = 2.0 * self.profile.r_body
        half_x, half_y = 0.5 * (hi - lo) + margin
        # the window's projection: proj[0] = 1 / tan(half horizontal fov), proj[5] = vertical
        cam = p.getDebugVisualizerCamera(physicsClientId=self.client)
        proj = cam[3] if len(cam) > 3 and len(cam[3]) == 16 else None
        tx, ty = (1.0 / proj[0], 1.0 / proj[5]) if proj and proj[0] > 0 and proj[5] > 0 else \
            (math.tan(math.radians(30.0)),) * 2
        # 15% more: the robots' tops are nearer the camera than the ground it aims at
        distance = 1.15 * max(half_x / tx, half_y / ty, 8.0 * self.profile.r_body)
        p.resetDebugVisualizerCamera(cameraDistance=float(distance), cameraYaw=0.0,
                                     cameraPitch=-89.0,
                                     cameraTargetPosition=(float(centre[0]), float(centre[1]), 0.0),
                                     physicsClientId=self.client)

    # ------------------------------------------------------------------ stepping
    def step(self, velocities: np.ndarray) -> None:
        """Hold planar commands (n, 2) m/s for one control period dt."""
        self._check_open()
        f = np.asarray(velocities, dtype=float)
        if f.shape != (self._n, 2):
            raise InputError(f"step needs velocities of shape ({self._n}, 2), got {f.shape}")
        if not np.all(np.isfinite(f)):
            raise InputError("step velocities must be finite")
        # (U1)-(U4), and U5 on the motion the robot really makes: its real planar velocity (a fast robot
        # that turns also skids sideways) gives its stopping distance at the braking deceleration;
        # U6 (accel_limit > 0) caps speed-ups to what the tyres transmit
        foot, ang = self._foot_velocities() if self.settings.safety_limit else (None, None)
        self._vel = (foot, ang) if foot is not None else None
        v, omega, wl, wr = drive_commands(
            f, self._head, self._pos, self.params, r_body=self.profile.r_body, dt=self.dt,
            safety_limit=self.settings.safety_limit, planar_velocity=None if foot is None else foot[:, :2],
            yaw_rate=None if ang is None else ang[:, 2], deceleration=self.settings.braking_deceleration,
            tree=self._kdtree(), wobble=self.settings.spin_wobble, acceleration=self.settings.accel_limit)
        if self.actuator_noise > 0:
            wl = wl * (1.0 + self._noise_rng.normal(0.0, self.actuator_noise, wl.shape))
            wr = wr * (1.0 + self._noise_rng.normal(0.0, self.actuator_noise, wr.shape))
        if self._frozen.any():
            v[self._frozen] = omega[self._frozen] = 0.0
            wl[self._frozen] = wr[self._frozen] = 0.0
        self._send_wheels(wl, wr)
        self._last_v, self._last_omega = v, omega
        self._run_physics()

    def step_wheels(self, w_left: np.ndarray, w_right: np.ndarray) -> None:
        """Hold wheel angular speeds (rad/s, each (n,)) for one control period (tests, tuning)."""
        self._check_open()
        wl = np.broadcast_to(np.asarray(w_left, dtype=float), (self._n,)).copy()
        wr = np.broadcast_to(np.asarray(w_right, dtype=float), (self._n,)).copy()
        r, b = self.profile.wheel_radius, self.profile.wheel_separation
        self._last_v = 0.5 * r * (wl + wr)
        self._last_omega = r * (wr - wl) / b
        self._vel = None
        self._send_wheels(wl, wr)
        self._run_physics()

    def _send_wheels(self, wl: np.ndarray, wr: np.ndarray) -> None:
        self._hand_over()
        for cid, anchors in zip(self._cids, self._anchors):   # once per period, before its physics
            hold_anchors(cid, anchors)
        self._send_wheel_targets(wl, wr)
        if self._sleep is not None:     # after the targets, in the order the workers use (bullet_host)
            wake, sleep = self._sleep_plan(wl, wr)
            robots = np.concatenate([wake, sleep])
            set_activation(zip(np.asarray(self._cids)[self._owner[robots]].tolist(), self._bodies[robots].tolist(),
                               [True] * len(wake) + [False] * len(sleep)), self._sleep.threshold)

    def _send_wheel_targets(self, wl: np.ndarray, wr: np.ndarray, force: np.ndarray | None = None) -> None:
        """Set the wheel motors' target speeds; a robot whose targets did not change is skipped
        (pybullet keeps a motor's target until it is set again: the same physics), unless
        ``force`` marks it."""
        idx = self._wheel_idx
        forces = [self.wheel_torque, self.wheel_torque]
        vel = p.VELOCITY_CONTROL
        wl = np.asarray(wl, dtype=float)
        wr = np.asarray(wr, dtype=float)
        old_l, old_r = self._sent
        change = (wl != old_l) | (wr != old_r)
        if force is not None:
            change |= force
        changed = np.flatnonzero(change)
        if len(self._cids) == 1:
            cid = self.client
            if len(changed) == self._n:
                todo = zip(self._body_list, wl.tolist(), wr.tolist())
            else:
                todo = zip(self._bodies[changed].tolist(), wl[changed].tolist(), wr[changed].tolist())
            for b, a, c in todo:
                p.setJointMotorControlArray(b, idx, vel, targetVelocities=(a, c), forces=forces,
                                            physicsClientId=cid)
        else:
            cids = np.asarray(self._cids)[self._owner[changed]].tolist()
            for cid, b, a, c in zip(cids, self._bodies[changed].tolist(), wl[changed].tolist(),
                                    wr[changed].tolist()):
                p.setJointMotorControlArray(b, idx, vel, targetVelocities=(a, c), forces=forces,
                                            physicsClientId=cid)
        self._sent = (wl.copy(), wr.copy())

    def _update_members(self) -> None:
        """Per client: its robots, their bodies and the body -> robot map (after reset, hand-over)."""
        self._members = [np.flatnonzero(self._owner == c) for c in range(len(self._cids))]
        self._member_bodies = [self._bodies[m].tolist() for m in self._members]
        self._body_list = self._bodies.tolist()
        self._index_of = []
        for c, (mine, bodies) in enumerate(zip(self._members, self._member_bodies)):
            top = max([self._planes[c], *bodies, *self._anchors[c]]) + 1
            index_of = np.full(top, -1, dtype=int)
            index_of[bodies] = mine
            self._index_of.append(index_of)

    def _hand_over(self) -> None:
        """Move robots that left their client's region (by more than handover_margin) to the client
        of their new region, with their full state; redraw the borders when a client is overfull."""
        if self._grid is None:
            return
        owner, moving = self._next_owners(len(self._cids))
        if len(moving) == 0:
            return
        if self._sleep is not None:
            self._sleep.forget(moving)
        for pool in self._ghosts:     # ghosts are placed again by the next period's plan
            pool.keep_only(set())
        wheels = self._wheel_idx
        # every leaving robot is removed before any arriving one is loaded (body ids are reused,
        # so this order makes them the same whichever process runs a client: bullet_parallel)
        states = {}
        for i in moving.tolist():
            old = self._cids[self._owner[i]]
            states[i] = capture_state(old, int(self._bodies[i]), wheels)
            p.removeBody(int(self._bodies[i]), physicsClientId=old)
        for i in moving.tolist():
            self._bodies[i] = self._arrive(self._cids[owner[i]], self._anchor_bits[owner[i]], states[i])
        self._owner = owner
        self._handovers += len(moving)
        self._update_members()
        # the new bodies' motors must get their robots' targets (the caller sends the others)
        force = np.zeros(self._n, dtype=bool)
        force[moving] = True
        self._send_wheel_targets(*self._sent, force=force)

    def _next_owners(self, k: int) -> tuple[np.ndarray, np.ndarray]:
        """Each robot's client after this period's hand-overs (the borders of the k regions are drawn
        again when a client is overfull), and the robots that change client."""
        if max(len(m) for m in self._members) > REBALANCE * self.settings.robots_per_client:
            self._grid = RegionGrid(self._pos, k)
            self._rebalances += 1
        owner = self._grid.owners(self._pos, self._owner, self.settings.handover_margin)
        return owner, np.flatnonzero(owner != self._owner)

    def _arrive(self, cid: int, bits: list[int], state: tuple) -> int:
        """Load a handed-over robot in client ``cid`` (anchor bits ``bits``) with its ``state``."""
        with quiet_stdout():
            body = self._load_robot(cid, 0.0, 0.0, (0.0, 0.0, 0.0, 1.0))
        self._configure_robot(cid, body, bits[-1] if bits else 0)
        restore_state(cid, body, self._wheel_idx, state)
        return body

    def _kdtree(self) -> cKDTree:
        """A k-d tree on the current positions (shared by U5 and the contact pairs of a step)."""
        if self._tree is None:
            self._tree = cKDTree(self._pos)
        return self._tree

    def _per_body(self, get, width: int) -> np.ndarray:
        """(n, width) floats from a per-body pybullet getter that returns two 3- or 4-tuples."""
        if len(self._cids) == 1:
            cid = self.client
            flat = _chain(_chain(get(b, physicsClientId=cid) for b in self._body_list))
            return np.fromiter(flat, dtype=float, count=width * self._n).reshape(self._n, width)
        out = np.empty((self._n, width))
        for cid, mine, bodies in zip(self._cids, self._members, self._member_bodies):
            if bodies:
                flat = _chain(_chain(get(b, physicsClientId=cid) for b in bodies))
                out[mine] = np.fromiter(flat, dtype=float, count=width * len(bodies)).reshape(-1, width)
        return out

    def _read_poses(self) -> None:
        # one flat float array straight from pybullet's ((x, y, z), (qx, qy, qz, qw)) tuples
        st = self._per_body(p.getBasePositionAndOrientation, 7)
        com, q = st[:, :3], st[:, 3:]
        self._com_quat = q
        # pybullet returns the root's inertial (COM) frame; go back to the base_footprint frame.
        if self._local_inertial_rotated:
            q = quat_mul(q, self._local_inertial_inv)
        foot = com - quat_rotate(q, self._local_inertial_pos) if self._local_inertial_offset \
            else com
        self._com_pos = com
        self._foot = foot
        self._quat = q
        self._pos = foot[:, :2].copy()
        self._head = yaw(q)
        self._tree = None
        self._pairs = None

    # ------------------------------------------------------------------ state
    @property
    def n(self) -> int:
        return self._n

    @property
    def positions(self) -> np.ndarray:
        return self._pos.copy()

    @property
    def headings(self) -> np.ndarray:
        return self._head.copy()

    @property
    def time(self) -> float:
        return self._steps / self.physics_hz

    @property
    def last_commands(self) -> tuple[np.ndarray, np.ndarray]:
        """(v, omega) sent in the last step, after the transform and saturation."""
        return self._last_v.copy(), self._last_omega.copy()

    def _foot_velocities(self) -> tuple[np.ndarray, np.ndarray]:
        """World-frame velocity (n, 3) of each footprint point and angular velocity (n, 3)."""
        st = self._per_body(p.getBaseVelocity, 6)
        lin, ang = st[:, :3], st[:, 3:]
        # velocity of the footprint point: v_com + omega x (r_foot - r_com); np.cross written out
        # (the same products and differences, without np.cross's per-call set-up)
        rel = self._foot - self._com_pos
        ax, ay, az = ang[:, 0], ang[:, 1], ang[:, 2]
        rx, ry, rz = rel[:, 0], rel[:, 1], rel[:, 2]
        out = np.empty((self._n, 3))
        out[:, 0] = ay * rz - az * ry
        out[:, 1] = az * rx - ax * rz
        out[:, 2] = ax * ry - ay * rx
        out += lin
        return out, ang

    def body_velocities(self) -> tuple[np.ndarray, np.ndarray]:
        """Achieved (forward speed along the heading m/s, yaw rate rad/s) of each footprint."""
        self._check_open()
        v_foot, ang = self._foot_velocities()
        c, s = np.cos(self._head), np.sin(self._head)
        return v_foot[:, 0] * c + v_foot[:, 1] * s, ang[:, 2].copy()

    def tilts(self) -> np.ndarray:
        """Angle (rad) between each robot's up axis and the world vertical."""
        up = quat_rotate(self._quat, np.array([0.0, 0.0, 1.0]))
        return np.arccos(np.clip(up[:, 2], -1.0, 1.0))

    def heights(self) -> np.ndarray:
        """z of each robot's base_footprint (m); ~0 while it stands on the ground."""
        return self._foot[:, 2].copy()

    def contacts(self) -> list[Contact]:
        return list(self._contacts)

    def freeze(self, mask: np.ndarray) -> None:
        """Robots where ``mask`` is true ignore their commands: wheels held at speed 0."""
        m = np.asarray(mask, dtype=bool).reshape(-1)
        if m.shape != (self._n,):
            raise InputError(f"freeze mask must have {self._n} entries, got {m.shape[0]}")
        self._frozen = self._frozen | m

    @property
    def frozen(self) -> np.ndarray:
        return self._frozen.copy()

    def close(self) -> None:
        if not self._closed:
            self._closed = True
            if not self.gui:     # DIRECT clients are kept for the next world (bullet_engine.release_direct)
                for cid in self._cids:
                    release_direct(cid)
                return
            try:
                with quiet_stdout():   # the GUI prints its shutdown to stdout
                    p.disconnect(physicsClientId=self.client)
            except p.error:
                pass

    def _check_open(self) -> None:
        if self._closed:
            raise RuntimeError("this BulletWorld is closed")

    def __enter__(self) -> BulletWorld:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def __del__(self) -> None:
        try:
            self.close()
        except Exception:
            pass
