"""Contact sensing of the bullet world: which robot pairs touched, and when (a mixin of BulletWorld).

With ``contact_polling="physics"`` (the default) contacts are looked for after every physics
step, so a touch that lasts one physics step is still seen. Before each control period a k-d tree
on the poses picks the pairs that could touch within it: centre distance below
2 r_body + 2 (1.5 v_max dt + 2 cm) + 1 cm. Each pair is queried with ``getContactPoints(a, b)``
after every physics step from the first one at which it could touch (the same bound with the
time so far instead of dt), until it is seen. After the last physics step the poses are read, and
if some robot broke the bounds behind the pair list (it travelled more than
1.5 v_max (dt - one physics step) plus its lean, with 2 cm for the lean), one global
``getContactPoints()`` call, filtered to robot-robot pairs, is the safety net. A global call
returns every wheel-ground point too, so it costs far more per robot than a pair query; when the
pair queries would cost more than a global call every physics step, the global call is used every
step (``"physics-global"`` always does so: the reference, which the tests compare against).
``"control"`` polls only once per period: as fast, but it misses short touches (in a crowded
paper-sim trial it saw 269 of 389 pair-steps and 84 of 101 pairs).

`contacts()` returns one `Contact(t, i, j)` per touching pair per control period, where t is the
first physics step of that period in which they touched. A pair touches when a contact point has
distance <= ``contact_tolerance`` (0.1 mm).
"""

from __future__ import annotations

import numpy as np

from .base import Contact
from .bullet_engine import p
from .bullet_schedule import PeriodSteps, SourcePoses, step_schedule


def ghost_needs(i: np.ndarray, j: np.ndarray, first: np.ndarray, own: np.ndarray, k: int) -> list[dict[int, int]]:
    """Per client: robot -> the first physics step its ghost is needed from there, for the candidate
    pairs (i, j) with their first steps whose robots are in different clients (``own``); robots in
    ascending order (the order the ghosts are made and placed in)."""
    cross = own[i] != own[j]
    robot = np.concatenate([j[cross], i[cross]])
    where = np.concatenate([own[i[cross]], own[j[cross]]])
    start = np.concatenate([first[cross], first[cross]])
    key = robot * k + where
    order = np.lexsort((start, key))
    key, start = key[order], start[order]
    head = np.ones(len(key), dtype=bool)
    head[1:] = key[1:] != key[:-1]
    key, start = key[head], start[head]
    robot, where = np.divmod(key, k)
    needs: list[dict[int, int]] = [{} for _ in range(k)]
    for r, c, s0 in zip(robot.tolist(), where.tolist(), start.tolist()):
        needs[c][r] = s0
    return needs


def prefer_global(pairs: int, first: np.ndarray, n: int, clients: int, substeps: int) -> bool:
    """Whether one global query per client and physics step costs less than the period's pair
    queries. Measured: a pair query costs about (2 + 0.035 m) us in a client of m robots, the
    global query about 9 m us (it returns every ground contact too)."""
    queries = pairs * substeps - int(first.sum())
    return queries * (2.0 + 0.035 * n / clients) > 9.0 * n * substeps


def ghost_touches(pool, body: int, robot: int, pos, orn, tol: float) -> bool:
    """Whether ``body`` touches (within ``tol``) the ghost of ``robot`` from ``pool`` placed at (pos, orn):
    the exact check across clients, nothing stepped."""
    ghost = pool.take(robot)
    p.resetBasePositionAndOrientation(ghost, pos, orn, physicsClientId=pool.cid)
    return bool(p.getClosestPoints(body, ghost, tol, physicsClientId=pool.cid))


def touching_robots(points, plane: int, tol: float, robot_of) -> list[tuple[int, int]]:
    """(i, j) with i < j for each of pybullet's contact ``points`` of one client that joins two different
    robots (or a robot and another robot's ghost) within ``tol``; ``robot_of(body)``: the robot a body
    stands for, -1 for none. Nearly all points are wheels and casters on the ``plane``: they go first."""
    out = []
    for pt in points:
        a, b = pt[1], pt[2]
        if a == plane or b == plane or pt[8] > tol or a == b:
            continue
        i, j = robot_of(a), robot_of(b)
        if i >= 0 and j >= 0 and i != j:
            out.append((i, j) if i < j else (j, i))
    return out


class ContactSensing:
    """The physics loop with contact polling; expects the attributes BulletWorld sets up."""

    def _candidate_pairs(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Pairs (i, j) whose bodies could touch within the next control period, and for each the
        first physics step (0-based) of the period at which they could; sorted by that step.

        A footprint moves at most |v| <= v_max; the margin allows 1.5 v_max per robot (transients,
        pushes), 2 cm of tilt of the body's top edge per robot and 1 cm of slack. After s physics
        steps of h each, two robots at centre distance d can touch only if
        d <= 2 r_body + 2 (1.5 v_max s h + 0.02) + 0.01; s = substeps is the period's reach.
        """
        if self._pairs is None:      # once per period (also wanted by the sleeping robots)
            self._pairs = self._find_candidate_pairs()
        return self._pairs

    def _find_candidate_pairs(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        none = np.zeros(0, dtype=int)
        if self._n < 2:
            return none, none, none
        r = self.profile.r_body
        slack = 2.0 * r + 2.0 * 0.02 + 0.01
        reach = slack + 2.0 * 1.5 * self.profile.v_max * self.dt
        ij = self._kdtree().query_pairs(reach, output_type="ndarray")
        if len(ij) == 0:
            return none, none, none
        i, j = ij[:, 0], ij[:, 1]
        if len(ij) <= 8:
            # a few pairs: polling them from the first step costs less than working out when
            return i, j, np.zeros(len(ij), dtype=int)
        x, y = self._pos[:, 0], self._pos[:, 1]
        dx, dy = x[j] - x[i], y[j] - y[i]
        d = np.sqrt(dx * dx + dy * dy)
        per_step = 2.0 * 1.5 * self.profile.v_max / self.physics_hz
        # first s with d <= slack + s per_step, less one step of slack; 0-based step s - 1
        first = np.clip(np.ceil((d - slack) / per_step).astype(int) - 2, 0, self.substeps - 1)
        order = np.argsort(first, kind="stable")
        return i[order], j[order], first[order]

    def _sleep_plan(self, wl: np.ndarray, wr: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """This period's (robots to wake, robots to put to sleep), `bullet_engine.RestSleep`: the
        contacts of the last period and the candidate pairs across clients go into it."""
        foot, ang = self._vel if self._vel is not None else self._foot_velocities()
        touching = np.zeros(self._n, dtype=bool)
        touching[[i for c in self._contacts for i in (c.i, c.j)]] = True
        i, j, _ = self._candidate_pairs()
        cross = self._owner[i] != self._owner[j]
        return self._sleep.update((wl == 0.0) & (wr == 0.0), foot, ang[:, 2], touching,
                                  (i[cross], j[cross]), self._com_pos)

    def _plan_period(self) -> tuple[list[tuple[int, int, int, int, int]], np.ndarray, list[tuple]]:
        """The pair queries (i, j, body a, body b, client) of the period with their first steps,
        and the ghosts to place (first step, source client, source body, client, ghost, robot).

        A pair in one client is queried there; a pair across clients is queried in the client of
        i, with the ghost of j. Each robot of such a pair gets a ghost in the other's client from
        the pair's first step on (bullet_regions.GhostPool).
        """
        i, j, first = self._candidate_pairs()
        b = self._bodies
        if len(self._cids) == 1:
            cid = self.client
            return [(a, c, x, y, cid) for a, c, x, y in zip(i.tolist(), j.tolist(), b[i].tolist(),
                                                            b[j].tolist())], first, []
        own, k = self._owner, len(self._cids)
        needs = ghost_needs(i, j, first, own, k)
        ghosts = []
        cids = self._cids
        for c, pool in enumerate(self._ghosts):
            for s0, r, ghost in pool.plan(needs[c]):
                ghosts.append((s0, cids[own[r]], int(b[r]), pool.cid, ghost, r))
        ghosts.sort(key=lambda g: g[0])
        pairs = []
        of = [pool.of for pool in self._ghosts]
        for a, c, x, y, ca, cc in zip(i.tolist(), j.tolist(), b[i].tolist(), b[j].tolist(),
                                      own[i].tolist(), own[j].tolist()):
            pairs.append((a, c, x, y if ca == cc else of[ca][c], cids[ca]))
        return pairs, first, ghosts

    def _run_physics(self) -> None:
        """Run one control period of physics steps, sensing contacts, then read the poses.

        The clients take their steps in the order of `bullet_schedule.step_schedule`: each as many
        in a row as its ghosts allow (a ghost needs its robot's pose after the step before). Each
        client gets the same calls in the same order whatever the order across clients; it only
        keeps one client's data in the CPU caches for longer (docs/physics.md, "the caches")."""
        cids = self._cids
        seen: dict[tuple[int, int], int] = {}
        mode = self.settings.contact_polling
        pairs: list[tuple[int, int, int, int, int]] = []
        first = np.zeros(0, dtype=int)
        ghosts: list[tuple] = []
        use_global_each_step = mode == "physics-global"
        if mode == "physics" or len(cids) > 1:
            pairs, first, ghosts = self._plan_period()
        if mode == "physics":
            use_global_each_step = prefer_global(len(pairs), first, self._n, len(cids), self.substeps)
        if mode != "physics" or use_global_each_step:
            pairs = []
        polled = mode != "control" and not use_global_each_step
        step0 = self._steps + 1
        self._step_clients(ghosts, list(zip(first.tolist(), pairs)), seen, step0, use_global_each_step, polled)
        start = self._pos
        self._read_poses()
        self._finish_period(seen, start, polled)

    def _finish_period(self, seen: dict[tuple[int, int], int], start: np.ndarray, polled: bool) -> None:
        """After a period's physics steps, with the poses read (``start``: the poses before them):
        the safety net when it is due, then the period's contacts from ``seen``."""
        if self.settings.contact_polling == "control" or (polled and self._outside_candidate_bounds(start)):
            # one global query after the last step: every touching pair ("control"), or the
            # safety net for a robot that broke the assumptions behind the candidate pairs
            self._safety_net(seen, self._steps + self.substeps)
        self._steps += self.substeps
        h = 1.0 / self.physics_hz
        self._contacts = [Contact(t=s * h, i=i, j=j) for (i, j), s in sorted(seen.items())]

    def _safety_net(self, seen: dict[tuple[int, int], int], step: int) -> None:
        """One global query in every client, then the exact check of pairs across clients."""
        self._poll_contacts(seen, step)
        if len(self._cids) > 1:
            self._check_across_clients(seen, step)

    def _step_clients(self, ghosts: list[tuple], pairs: list[tuple], seen: dict, step0: int,
                      use_global: bool, polled: bool) -> None:
        """The period's physics steps of every client in `step_schedule` order, with their ghosts
        and pair queries (``pairs``: (first step, pair), sorted by first step; a pair is queried
        in its client, pair[4]): `bullet_schedule.PeriodSteps`. Before step k a ghost stands where
        its robot was after its own client's step k - 1 (`SourcePoses`), or at the last period's
        pose for k = 0."""
        cids = self._cids
        com, quat = self._com_pos, self._com_quat
        placed = [(s0, src, body, cid, ghost, (com[r].tolist(), quat[r].tolist()) if s0 == 0 else None)
                  for s0, src, body, cid, ghost, r in ghosts]       # at step 0: the last period's poses

        index = {cid: c for c, cid in enumerate(cids)}

        def poll_global(cid: int, step: int) -> list:
            self._poll_client(seen, step, index[cid])
            return []

        run = PeriodSteps({cid: cid for cid in cids}, placed,
                          [(s0, q[4], q) for s0, q in pairs] if polled else [],
                          SourcePoses(ghosts, self.substeps), p.getBasePositionAndOrientation,
                          self.settings.contact_tolerance, step0, poll_global if use_global else None)
        for i, j, step in run.run(step_schedule(cids, [(g[3], g[1], g[0]) for g in ghosts], self.substeps)):
            seen[(i, j)] = step

    def _lean(self) -> np.ndarray:
        """How far each body's top edge leans out beyond r_body: body_top sin(tilt)."""
        # sin(tilt) from the z component of the body's up axis, 1 - 2 (qx^2 + qy^2) (1 if upside down)
        qx, qy = self._quat[:, 0], self._quat[:, 1]
        up_z = 1.0 - 2.0 * (qx * qx + qy * qy)
        sin_tilt = np.where(up_z > 0.0, np.sqrt(np.maximum(1.0 - up_z * up_z, 0.0)), 1.0)
        return self._body_top * sin_tilt

    def _outside_candidate_bounds(self, start: np.ndarray) -> bool:
        """Whether, at the end of a period, a pair outside the candidate list could be touching.

        The candidate list allows each robot 1.5 v_max dt of travel and 2 cm for its body's tilt
        (its top edge leans out by at most body_top sin(tilt) beyond r_body). A pair outside
        it could touch only if some robot used more: travel from the period's start, plus one
        more physics step of 1.5 v_max (the contact points are from the step before the poses
        read now), plus its lean.
        """
        if self._n < 2:
            return False
        allowance = 1.5 * self.profile.v_max * (self.dt - 1.0 / self.physics_hz) + 0.02
        dx, dy = self._pos[:, 0] - start[:, 0], self._pos[:, 1] - start[:, 1]
        travel = np.sqrt(dx * dx + dy * dy)
        return bool(np.any(travel + self._lean() > allowance))

    def _check_across_clients(self, seen: dict[tuple[int, int], int], step: int) -> None:
        """Safety net across clients: every pair in different clients whose bodies could touch
        now (centre distance <= 2 (r_body + lean) + 1 cm) is checked exactly, with the ghost of j
        placed at j's pose in i's client (``getClosestPoints``, nothing stepped)."""
        reach = 2.0 * (self.profile.r_body + float(self._lean().max())) + 0.01
        ij = self._kdtree().query_pairs(reach, output_type="ndarray")
        own = self._owner
        tol = self.settings.contact_tolerance
        for i, j in ij[own[ij[:, 0]] != own[ij[:, 1]]].tolist():
            if (i, j) in seen:
                continue
            if ghost_touches(self._ghosts[own[i]], int(self._bodies[i]), j, self._com_pos[j].tolist(),
                             self._com_quat[j].tolist(), tol):
                seen[(i, j)] = step

    def _poll_contacts(self, seen: dict[tuple[int, int], int], step: int) -> None:
        """One global contact query per client, filtered to robot-robot (and robot-ghost) pairs."""
        for c in range(len(self._cids)):
            self._poll_client(seen, step, c)

    def _poll_client(self, seen: dict[tuple[int, int], int], step: int, c: int) -> None:
        """One global contact query in client c (its index), filtered to robot-robot (and
        robot-ghost) pairs; a pair keeps the first step it was seen at."""
        pts = p.getContactPoints(physicsClientId=self._cids[c])
        if not pts:
            return
        index_of, ghost_of = self._index_of[c], self._ghosts[c].robot if self._ghosts else {}
        top = len(index_of)

        def robot_of(body: int) -> int:
            i = int(index_of[body]) if body < top else -1
            return ghost_of.get(body, -1) if i < 0 else i

        for key in touching_robots(pts, self._planes[c], self.settings.contact_tolerance, robot_of):
            if seen.get(key, step) >= step:
                seen[key] = step
