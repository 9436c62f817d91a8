"""The bullet world's region split: several pybullet clients, each owning one region of the plane.

Why: Bullet scans its whole list of joint-motor constraints once per simulation island and physics
step, and every robot is an island with two wheel motors, a cost of order n^2 per client
(docs/physics.md). With k clients of about n / k robots each the term is n^2 / k, and the cost per
robot stays flat when k grows with n (``robots_per_client``).

The plane is split like a k-d tree: the robots' x coordinates into ``columns`` of equal counts,
then each column's y coordinates into ``rows`` of equal counts (`RegionGrid`). A robot belongs to
the client of its region, with hysteresis: it is handed over only once it is ``handover_margin``
beyond its owner's region, so a robot on a border does not bounce. When a client holds more than
REBALANCE times ``robots_per_client`` robots, the borders are drawn again from the current
positions.

A robot is handed over with its full state (`capture_state`, `restore_state`): base pose and
velocity, wheel joint angles and speeds; its motor targets are sent again by the world.

Contacts across a border: for every pair of robots in different clients that could touch within
the control period (the same conservative bound as the contact sensing's candidate pairs), each
robot gets a *ghost* in the other's client from the first physics step at which they could touch:
a body of mass 0 (static to Bullet) with the robot's own collision shapes, placed at the robot's
pose before every physics step (`GhostPool`). Bullet finds contacts from the poses at the start of
a step, so the ghost is exactly where its robot is when the step's contacts are found; a
robot-ghost contact is the robot-robot contact of the pair, and each robot is pushed back by the
other's ghost as by a wall.
"""

from __future__ import annotations

import math

import numpy as np

from .bullet_engine import BODY, p

REBALANCE = 2.0          # redraw the borders when a client holds more than this times its share
PARK = 1.0e4             # m: where unused ghosts wait (x), one metre apart (y)


def grid_shape(k: int) -> tuple[int, int]:
    """(columns, rows) of a grid of at least k regions, as square as possible."""
    columns = max(1, int(math.floor(math.sqrt(k))))
    return columns, -(-k // columns)


def client_count(n: int, robots_per_client: int) -> int:
    """How many clients n robots need at ``robots_per_client`` each (0: one client)."""
    if robots_per_client <= 0 or n <= robots_per_client:
        return 1
    columns, rows = grid_shape(-(-n // robots_per_client))
    return columns * rows


def _cuts(values: np.ndarray, parts: int) -> np.ndarray:
    """parts - 1 borders that split ``values`` into parts of (nearly) equal counts."""
    if parts <= 1 or len(values) == 0:
        return np.zeros(0)
    v = np.sort(values)
    at = (np.arange(1, parts) * len(v)) // parts
    lo, hi = v[np.maximum(at - 1, 0)], v[np.minimum(at, len(v) - 1)]
    return 0.5 * (lo + hi)          # midway between the neighbours on either side of a cut


class RegionGrid:
    """Regions of the plane: ``columns`` by x, each split into ``rows`` by y; region = column * rows + row."""

    def __init__(self, positions: np.ndarray, k: int) -> None:
        self.columns, self.rows = grid_shape(k)
        pos = np.asarray(positions, dtype=float).reshape(-1, 2)
        self.x_cuts = _cuts(pos[:, 0], self.columns)
        col = np.searchsorted(self.x_cuts, pos[:, 0], side="right")
        self.y_cuts = np.stack([_cuts(pos[col == c, 1], self.rows) if np.any(col == c)
                                else np.zeros(self.rows - 1) for c in range(self.columns)])
        inf = np.array([np.inf])
        self._x_lo = np.concatenate([-inf, self.x_cuts])
        self._x_hi = np.concatenate([self.x_cuts, inf])
        ones = np.full((self.columns, 1), np.inf)
        self._y_lo = np.concatenate([-ones, self.y_cuts], axis=1)
        self._y_hi = np.concatenate([self.y_cuts, ones], axis=1)

    @property
    def count(self) -> int:
        return self.columns * self.rows

    def region(self, positions: np.ndarray) -> np.ndarray:
        """The region of each position (n,)."""
        x, y = positions[:, 0], positions[:, 1]
        col = np.searchsorted(self.x_cuts, x, side="right")
        if self.rows == 1:
            return col
        row = np.empty(len(x), dtype=int)
        for c in range(self.columns):
            here = col == c
            row[here] = np.searchsorted(self.y_cuts[c], y[here], side="right")
        return col * self.rows + row

    def within(self, positions: np.ndarray, region: np.ndarray, margin: float) -> np.ndarray:
        """Whether each position lies inside its ``region`` widened by ``margin`` on every side."""
        col, row = np.divmod(region, self.rows)
        x, y = positions[:, 0], positions[:, 1]
        return ((x >= self._x_lo[col] - margin) & (x <= self._x_hi[col] + margin)
                & (y >= self._y_lo[col, row] - margin) & (y <= self._y_hi[col, row] + margin))

    def owners(self, positions: np.ndarray, owner: np.ndarray, margin: float) -> np.ndarray:
        """New owners: the region of each position, unless it is still within ``margin`` of its
        current owner's region (hysteresis)."""
        stay = self.within(positions, owner, margin)
        return np.where(stay, owner, self.region(positions))


def capture_state(cid: int, body: int, wheels: list[int]) -> tuple:
    """Base pose and velocity (pybullet's base frame: the inertial frame) and wheel joint states."""
    pos, orn = p.getBasePositionAndOrientation(body, physicsClientId=cid)
    lin, ang = p.getBaseVelocity(body, physicsClientId=cid)
    joints = [s[:2] for s in p.getJointStates(body, wheels, physicsClientId=cid)]
    return pos, orn, lin, ang, joints


def restore_state(cid: int, body: int, wheels: list[int], state: tuple) -> None:
    pos, orn, lin, ang, joints = state
    p.resetBasePositionAndOrientation(body, pos, orn, physicsClientId=cid)
    p.resetBaseVelocity(body, lin, ang, physicsClientId=cid)
    for j, (angle, speed) in zip(wheels, joints):
        p.resetJointState(body, j, angle, speed, physicsClientId=cid)


def ghost_shape(src: int, body: int, cid: int) -> int:
    """A collision shape in client ``cid`` made of the root collision shapes of ``body`` in client
    ``src`` (in its inertial frame, as pybullet reports them): spheres, boxes, cylinders, capsules
    and meshes."""
    kinds, radii, halves, lengths, files, scales, frames, turns = [], [], [], [], [], [], [], []
    for shape in p.getCollisionShapeData(body, -1, physicsClientId=src):
        kind, dims, name, frame, turn = shape[2], shape[3], shape[4], shape[5], shape[6]
        kinds.append(kind)
        radii.append(dims[1] if kind in (p.GEOM_CYLINDER, p.GEOM_CAPSULE) else dims[0])
        lengths.append(dims[0] if kind in (p.GEOM_CYLINDER, p.GEOM_CAPSULE) else 0.0)
        halves.append([0.5 * d for d in dims] if kind == p.GEOM_BOX else [0.0, 0.0, 0.0])
        files.append(name.decode() if kind == p.GEOM_MESH else "")
        scales.append(list(dims) if kind == p.GEOM_MESH else [1.0, 1.0, 1.0])
        frames.append(frame)
        turns.append(turn)
    return p.createCollisionShapeArray(
        kinds, radii=radii, halfExtents=halves, lengths=lengths, fileNames=files, meshScales=scales,
        collisionFramePositions=frames, collisionFrameOrientations=turns, physicsClientId=cid)


class GhostPool:
    """Ghosts (static copies of robots' collision shapes) in one client; see the module docstring.

    ``of`` maps a robot index to its ghost body while it has one; ``robot`` the other way round.
    Ghosts are made when first needed and parked far away when not; ``placed``: those not parked.
    """

    def __init__(self, cid: int, shape: int) -> None:
        self.cid = cid
        self.shape = shape
        self.free: list[int] = []
        self.of: dict[int, int] = {}
        self.robot: dict[int, int] = {}
        self.placed: set[int] = set()

    def take(self, robot: int) -> int:
        """The ghost of ``robot`` in this client (made or taken from the parked ones)."""
        ghost = self.of.get(robot)
        if ghost is not None:
            self.placed.add(ghost)
            return ghost
        if self.free:
            ghost = self.free.pop()
        else:
            ghost = p.createMultiBody(0.0, self.shape, basePosition=(PARK, 0.0, -1.0),
                                      physicsClientId=self.cid)
            # a ghost touches robot bodies only (not the ground, not the robots' wheels)
            p.setCollisionFilterGroupMask(ghost, -1, BODY, BODY, physicsClientId=self.cid)
            self._park(ghost)
        self.of[robot] = ghost
        self.robot[ghost] = robot
        self.placed.add(ghost)        # the caller places it
        return ghost

    def _park(self, ghost: int) -> None:
        p.resetBasePositionAndOrientation(ghost, (PARK, float(ghost), -1.0), (0.0, 0.0, 0.0, 1.0),
                                          physicsClientId=self.cid)
        self.placed.discard(ghost)

    def plan(self, needs: dict[int, int]) -> list[tuple[int, int, int]]:
        """Ghosts for the robots in ``needs`` (robot -> first physics step it is needed at), as
        (first step, robot, ghost); every other ghost is parked, and so is a needed one until its
        first step (it must not stand where its robot was)."""
        self.keep_only(needs)
        out = []
        for robot, start in needs.items():
            ghost = self.of.get(robot)
            if ghost is not None and start > 0 and ghost in self.placed:
                self._park(ghost)
            ghost = self.take(robot)          # marked placed: the caller places it at `start`
            out.append((start, robot, ghost))
        return out

    def keep_only(self, robots) -> None:
        """Park and free every ghost whose robot is not in ``robots``."""
        for robot in [r for r in self.of if r not in robots]:
            ghost = self.of.pop(robot)
            del self.robot[ghost]
            if ghost in self.placed:
                self._park(ghost)
            self.free.append(ghost)
