"""The worker side of the bullet world's worker processes (``[bullet] workers``, `bullet_parallel`).

A `RegionHost` owns some of the region clients of a split world (`bullet_regions`) and runs them
on batched commands: one message per control period (hand-overs, wheel targets, the period's
ghosts, contact pairs and the worker's share of the step schedule; the poses and velocities come
back as numpy arrays), and, while a ghost in one of its clients stands for a robot that another
worker runs, one exchange of those robots' poses between two rounds of the schedule
(`bullet_schedule.round_schedule`: each client as many steps in a row as the poses known allow).
Every client gets the same pybullet calls, in the same order, with the
same arguments as in the one-process world (`BulletWorld`; the configuration calls are its own
methods, run on a `BulletWorld` held here), so each client's physics is bit for bit the same.

`serve` is the process's loop: it answers until told to close or until its pipe ends (the world's
process is gone), then disconnects every client.
"""

from __future__ import annotations

import pickle
import traceback
from dataclasses import replace

import numpy as np

from .bullet_contacts import ghost_touches, touching_robots
from .bullet_schedule import PeriodSteps, SourcePoses
from .bullet_engine import hold_anchors, inertial_frame, p, quiet_stdout, set_activation
from .bullet_regions import GhostPool, capture_state, ghost_shape


class RegionHost:
    """Region clients of one worker; see the module docstring. Robots are named by their index in
    the world; ``body`` and ``where`` give each local robot's body id and client (the world's
    client index)."""

    def __init__(self, profile, dt: float, settings) -> None:
        from .bullet import BulletWorld

        # the world's own set-up methods, with its settings; its first client holds one probe robot
        # (link map, inertial frame, ghost shape) and is never stepped
        self.w = BulletWorld(profile, dt, settings=replace(settings, workers=1))
        self.probe = -1
        self.cid: dict[int, int] = {}
        self.body: dict[int, int] = {}
        self.where: dict[int, int] = {}
        self.pools: dict[int, GhostPool] = {}
        self.anchors: dict[int, list[int]] = {}
        self.bits: dict[int, list[int]] = {}
        self.planes: dict[int, int] = {}

    # ------------------------------------------------------------------ set-up
    def op_reset(self, clients, robots, owner, xy, quats) -> dict:
        """Fresh clients ``clients``; robot ``robots[t]`` in client ``owner[t]`` at ``xy[t]``."""
        w = self.w
        w._use_clients(1 + len(clients))
        if self.probe < 0:
            w._setup_engine(w.client)
            with quiet_stdout():
                self.probe = w._load_robot(w.client, 0.0, 0.0, (0.0, 0.0, 0.0, 1.0))
            w._take_links(w.client, self.probe)
        self.cid = {c: w._cids[1 + t] for t, c in enumerate(clients)}
        self.planes = {c: w._setup_engine(self.cid[c]) for c in clients}
        robots, owner = [int(r) for r in robots], [int(c) for c in owner]
        with quiet_stdout():
            bodies = [w._load_robot(self.cid[c], x, y, q) for c, (x, y), q in
                      zip(owner, np.asarray(xy).tolist(), np.asarray(quats).tolist())]
        self.body, self.where = dict(zip(robots, bodies)), dict(zip(robots, owner))
        for c in clients:
            self.anchors[c], self.bits[c] = w._configure_client(
                self.cid[c], [b for b, o in zip(bodies, owner) if o == c])
        self.pools = {c: GhostPool(self.cid[c], ghost_shape(w.client, self.probe, self.cid[c])) for c in clients}
        info = None
        if 0 in self.body:       # the world reads the inertial frame and body height off robot 0
            info = inertial_frame(self.cid[self.where[0]], self.body[0])
        return {"bodies": bodies, "info": info, "state": self.read()}

    def read(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(robots, poses (m, 7), velocities (m, 6)) of the local robots, in index order."""
        robots = sorted(self.body)
        get_pose, get_vel = p.getBasePositionAndOrientation, p.getBaseVelocity
        poses = np.empty((len(robots), 7))
        vels = np.empty((len(robots), 6))
        for t, r in enumerate(robots):
            b, cid = self.body[r], self.cid[self.where[r]]
            (x, y, z), q = get_pose(b, physicsClientId=cid)
            poses[t, :3], poses[t, 3:] = (x, y, z), q
            lin, ang = get_vel(b, physicsClientId=cid)
            vels[t, :3], vels[t, 3:] = lin, ang
        return np.asarray(robots, dtype=int), poses, vels

    # ------------------------------------------------------------------ hand-over
    def op_leave(self, robots) -> dict:
        """Park every ghost, then remove the leaving ``robots``; their states (as `capture_state`)."""
        for pool in self.pools.values():
            pool.keep_only(set())
        states = {}
        for r in robots:
            cid = self.cid[self.where.pop(r)]
            body = self.body.pop(r)
            states[r] = capture_state(cid, body, self.w._wheel_idx)
            p.removeBody(body, physicsClientId=cid)
        return states

    def _targets(self, robots, wl, wr) -> None:
        idx, vel = self.w._wheel_idx, p.VELOCITY_CONTROL
        forces = [self.w.wheel_torque, self.w.wheel_torque]
        for r, a, c in zip(robots, wl, wr):
            p.setJointMotorControlArray(self.body[r], idx, vel, targetVelocities=(a, c), forces=forces,
                                        physicsClientId=self.cid[self.where[r]])

    # ------------------------------------------------------------------ one control period
    def op_period(self, job: dict, exchange) -> dict:
        """Arrivals, wheel targets and one control period of physics steps with contact polling
        (the physics loop of `bullet_contacts.ContactSensing._run_physics`, for these clients).
        ``exchange(exports)`` sends the poses other workers' ghosts need after a round of steps and
        returns the poses this worker's ghosts need (between rounds, `_steps`)."""
        arrived = {}
        for r, c, state in job["loads"]:
            arrived[r] = self.body[r] = self.w._arrive(self.cid[c], self.bits[c], state)
            self.where[r] = c
        self._targets(*job["forced"])
        for c, cid in self.cid.items():
            hold_anchors(cid, self.anchors[c])
        self._targets(*job["targets"])
        wake, sleep, threshold = job["activation"]      # after the targets, as in one process
        set_activation([(self.cid[self.where[r]], self.body[r], up) for rs, up in ((wake, True), (sleep, False))
                        for r in rs], threshold)
        ghosts = []
        for c, pool in self.pools.items():
            ghosts += [(s0, job["src"][r], r, c, g, job["com0"].get(r))
                       for s0, r, g in pool.plan(job["needs"].get(c, {}))]
        ghosts.sort(key=lambda g: g[0])
        pairs = []
        for i, j, s0 in job["pairs"]:
            c = self.where[i]
            other = self.body[j] if self.where.get(j) == c else self.pools[c].of[j]
            pairs.append((s0, c, (i, j, self.body[i], other, self.cid[c])))
        hits = self._steps(job, ghosts, pairs, exchange)
        return {"hits": hits, "arrived": arrived, "state": self.read()}

    def _steps(self, job: dict, ghosts: list, pairs: list, exchange) -> list[tuple[int, int, int]]:
        """The period's physics steps in the rounds the world gives (`bullet_schedule.round_schedule`,
        the clients of this worker), with `PeriodSteps` as in one process. Between two rounds
        ``exchange`` sends the poses recorded this round that other workers' ghosts need and
        returns those this worker's ghosts need."""
        get_pose = p.getBasePositionAndOrientation

        def get(r: int, physicsClientId: int) -> tuple:
            return get_pose(self.body[r], physicsClientId=self.cid[physicsClientId])

        exported = {r for r, _ in job["exports"]}
        sources = SourcePoses(ghosts + [(s0, self.where[r], r) for r, s0 in job["exports"]], job["substeps"])
        poll_global = None
        if job["global"]:
            robot_at = self._robot_at()

            def poll_global(c: int, step: int) -> list[tuple[int, int]]:
                return [(i, j) for i, j, _ in self._poll_client(c, step, robot_at)]

        run = PeriodSteps(self.cid, ghosts, pairs, sources, get, job["tol"], job["step0"], poll_global)
        hits: list[tuple[int, int, int]] = []
        rounds, mark = job["rounds"], 0
        for t, order in enumerate(rounds):
            hits += run.run(order)
            if t < len(rounds) - 1:
                out = {key: pose for key, pose in sources.recorded(mark).items() if key[1] in exported}
                mark = sources.count()
                sources.take(exchange(out))
        return hits

    # ------------------------------------------------------------------ contact safety net
    def op_poll(self, step: int) -> list[tuple[int, int, int]]:
        """One global contact query per client, as `ContactSensing._poll_contacts`: (i, j, step)."""
        robot_at = self._robot_at()
        return [hit for c in self.cid for hit in self._poll_client(c, step, robot_at)]

    def _robot_at(self) -> dict[tuple[int, int], int]:
        """(client, body) -> robot, for this worker's robots."""
        return {(self.where[r], b): r for r, b in self.body.items()}

    def _poll_client(self, c: int, step: int, robot_at: dict) -> list[tuple[int, int, int]]:
        """One global contact query in client c, as `ContactSensing._poll_client`: (i, j, step)."""
        ghost_of = self.pools[c].robot

        def robot_of(body: int) -> int:
            return robot_at.get((c, body), ghost_of.get(body, -1))

        return [(i, j, step) for i, j in touching_robots(p.getContactPoints(physicsClientId=self.cid[c]),
                                                         self.planes[c], self.w.settings.contact_tolerance, robot_of)]

    def op_cross(self, items) -> list[tuple[int, int]]:
        """Exact checks of pairs across clients (`ContactSensing._check_across_clients`): for each
        (i, j, position, orientation) j's ghost at that pose in i's client; the touching pairs."""
        tol = self.w.settings.contact_tolerance
        out = []
        for i, j, pos, orn in items:
            if ghost_touches(self.pools[self.where[i]], self.body[i], j, pos, orn, tol):
                out.append((i, j))
        return out

    def close(self) -> None:
        self.w.close()


def _error(exc: BaseException) -> BaseException:
    """``exc`` if it can cross the pipe, else a RuntimeError with its traceback."""
    try:
        pickle.dumps(exc)
        return exc
    except Exception:
        return RuntimeError("".join(traceback.format_exception(type(exc), exc, exc.__traceback__)))


def main(fd: int) -> None:
    """A worker process on socket ``fd``: (profile, dt, settings) come first, then `serve`."""
    from multiprocessing.connection import Connection

    serve(Connection(fd))


def serve(conn) -> None:
    """Build a `RegionHost` from the first message, then answer ("ok", result) or ("error",
    exception) to each (operation, arguments) message; stop on "close" or when the socket ends."""
    host = None
    try:
        host = RegionHost(*conn.recv())
        conn.send(("ok", None))

        def exchange(exports):
            conn.send(("poses", exports))
            return conn.recv()

        while True:
            try:
                op, args = conn.recv()
            except (EOFError, OSError):
                break
            if op == "close":
                break
            try:
                extra = (exchange,) if op == "period" else ()
                conn.send(("ok", getattr(host, "op_" + op)(*args, *extra)))
            except (EOFError, OSError):
                break
            except Exception as exc:
                conn.send(("error", _error(exc)))
    except (EOFError, OSError, KeyboardInterrupt):
        pass
    except Exception as exc:
        try:
            conn.send(("error", _error(exc)))
        except OSError:
            pass
    finally:
        if host is not None:
            host.close()
        conn.close()
