"""The bullet world with its region clients in worker processes (``[bullet] workers = K``).

ARGoS splits space among physics engines that run in parallel; the split bullet world
(`bullet_regions`) has the same structure, so its clients can run in K processes (`WorkerPool`,
each a `bullet_host.RegionHost` with pybullet in DIRECT mode). Client c goes to worker
``c * K // k`` (neighbouring regions share a worker). This process keeps everything that is not a
client: the region grid, the unicycle transform and U5, the candidate contact pairs, which robots
need ghosts where, and the contact bookkeeping.

Messages are batched per worker: one per control period (hand-overs, wheel targets, ghosts and
contact pairs out; contact hits, poses and velocities back as numpy arrays), two more in a period
with hand-overs or the contact safety net, and, in a period in which a ghost stands for a robot
of another worker, one exchange of those robots' poses between two rounds of the step schedule
(`bullet_schedule.round_schedule`, at most one per physics step), so that every ghost is where its
robot is at the start of each physics step, as in one process. Each client gets the
same pybullet calls in the same order, so the results are bit-identical to ``workers = 1``.

Shutdown: `close` (also at garbage collection, and after an error in a worker) ends every worker;
a worker whose socket ends (this process died) ends too. Up to ``robots_per_client`` robots there is
one client and it runs in this process.
"""

from __future__ import annotations

import socket
import subprocess
import sys
from multiprocessing.connection import Connection
from pathlib import Path

import numpy as np

from .bullet import BulletWorld
from .bullet_contacts import ghost_needs, prefer_global
from .bullet_engine import p, yaw_quaternions
from .bullet_regions import RegionGrid, client_count
from .bullet_schedule import round_schedule


class WorkerPool:
    """K worker processes (``python -c`` running `bullet_host.main`, DIRECT pybullet in each), each
    on one end of a socket pair. Workers are started as fresh interpreters, not forked: the calling
    program's threads and its main module are none of their business."""

    def __init__(self, count: int, profile, dt: float, settings) -> None:
        self.conns, self.procs = [], []
        root = str(Path(__file__).resolve().parents[2])
        package = __name__.rsplit(".", 1)[0]
        try:
            for _ in range(count):
                mine, theirs = socket.socketpair()
                code = (f"import sys; sys.path.insert(0, {root!r}); "
                        f"from {package}.bullet_host import main; main({theirs.fileno()})")
                proc = subprocess.Popen([sys.executable, "-c", code], pass_fds=(theirs.fileno(),),
                                        stdin=subprocess.DEVNULL)
                theirs.close()
                conn = Connection(mine.detach())
                self.conns.append(conn)
                self.procs.append(proc)
                conn.send((profile, dt, settings))
            for w in range(count):
                self.receive(w)
        except BaseException:
            self.close()
            raise

    @property
    def count(self) -> int:
        return len(self.conns)

    def send(self, w: int, op: str, *args) -> None:
        try:
            self.conns[w].send((op, args))
        except (OSError, ValueError):
            self.close()
            raise RuntimeError(f"bullet worker {w} is gone") from None

    def receive(self, w: int, kind: str = "ok"):
        """The next answer of worker w; an error there closes every worker and is raised here."""
        try:
            got, out = self.conns[w].recv()
        except (EOFError, OSError, ValueError):
            self.close()
            raise RuntimeError(f"bullet worker {w} ended unexpectedly") from None
        if got == "error":
            self.close()
            raise out
        if got != kind:
            self.close()
            raise RuntimeError(f"bullet worker {w} answered {got!r}, expected {kind!r}")
        return out

    def call_all(self, op: str, args: list[tuple]) -> list:
        """Send ``op`` with ``args[w]`` to every worker, then collect the answers (they run in parallel)."""
        for w, a in enumerate(args):
            self.send(w, op, *a)
        return [self.receive(w) for w in range(self.count)]

    def pids(self) -> list[int]:
        return [proc.pid for proc in self.procs]

    def close(self) -> None:
        """End every worker: ask, wait a moment, then terminate; no process is left behind."""
        conns, procs, self.conns, self.procs = self.conns, self.procs, [], []
        for conn in conns:
            try:
                conn.send(("close", ()))
            except (OSError, ValueError):
                pass
        for proc in procs:
            try:
                proc.wait(timeout=5.0)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait(timeout=5.0)
        for conn in conns:
            conn.close()


class ParallelBulletWorld(BulletWorld):
    """`BulletWorld` with ``workers`` > 1 (made by ``BulletWorld(...)`` itself); see the module
    docstring. ``worker_pids()``: the worker processes' ids (empty while there is one client)."""

    def __init__(self, *args, **kwargs) -> None:
        self._pool: WorkerPool | None = None
        self._parallel = False
        super().__init__(*args, **kwargs)
        self._worker_of = np.zeros(0, dtype=int)

    def worker_pids(self) -> list[int]:
        return [] if self._pool is None else self._pool.pids()

    def _stop_pool(self) -> None:
        if self._pool is not None:
            self._pool.close()
            self._pool = None

    # ------------------------------------------------------------------ set-up
    def reset(self, positions: np.ndarray, headings: np.ndarray) -> None:
        self._check_open()
        pos, head = self._checked_start(positions, headings)
        n = len(pos)
        k = client_count(n, self.settings.robots_per_client)
        if k == 1:
            self._parallel = False
            self._stop_pool()
            return super().reset(pos, head)
        count = min(self.settings.workers, k)
        if self._pool is None or self._pool.count != count:
            self._stop_pool()
            self._pool = WorkerPool(count, self.profile, self.dt, self.settings)
        self._parallel = False
        self._clear_state()
        self._grid = RegionGrid(pos, k)
        owner = self._grid.region(pos)
        self._worker_of = (np.arange(k) * count) // k
        quats = yaw_quaternions(head)
        jobs, mine = [], []
        for w in range(count):
            robots = np.flatnonzero(self._worker_of[owner] == w)
            mine.append(robots)
            jobs.append((np.flatnonzero(self._worker_of == w).tolist(), robots.tolist(),
                         owner[robots].tolist(), pos[robots], quats[robots]))
        replies = self._pool.call_all("reset", jobs)
        self._parallel = True
        self._n, self._k, self._owner = n, k, owner
        self._bodies = np.empty(n, dtype=int)
        for robots, reply in zip(mine, replies):
            self._bodies[robots] = reply["bodies"]
        self._set_inertial(*next(r["info"] for r in replies if r["info"] is not None))
        self._members = [np.flatnonzero(owner == c) for c in range(k)]
        self._frozen = np.zeros(n, dtype=bool)
        self._last_v, self._last_omega = np.zeros(n), np.zeros(n)
        self._sent = (np.zeros(n), np.zeros(n))
        self._start_sleep(n)
        self._take_states([r["state"] for r in replies])
        self._read_poses()

    def _take_states(self, states) -> None:
        """Poses and velocities of every robot from the workers' (robots, poses, velocities)."""
        self._state_pose = np.empty((self._n, 7))
        self._state_vel = np.empty((self._n, 6))
        for robots, poses, vels in states:
            self._state_pose[robots] = poses
            self._state_vel[robots] = vels

    def _per_body(self, get, width: int) -> np.ndarray:
        if not self._parallel:
            return super()._per_body(get, width)
        return (self._state_vel if get is p.getBaseVelocity else self._state_pose).copy()

    # ------------------------------------------------------------------ one control period
    def _send_wheels(self, wl: np.ndarray, wr: np.ndarray) -> None:
        if not self._parallel:
            return super()._send_wheels(wl, wr)
        loads, forced = self._hand_over_workers()
        wl, wr = np.asarray(wl, dtype=float), np.asarray(wr, dtype=float)
        changed = np.flatnonzero((wl != self._sent[0]) | (wr != self._sent[1]))
        self._sent = (wl.copy(), wr.copy())
        none = np.zeros(0, dtype=int)
        wake, sleep = (none, none) if self._sleep is None else self._sleep_plan(wl, wr)
        self._pending = (loads, forced, changed, wl, wr, wake, sleep)

    def _hand_over_workers(self) -> tuple[list[list], np.ndarray]:
        """Hand-overs as `BulletWorld._hand_over`: every worker parks its ghosts and removes its
        leaving robots; the arrivals go with the period's job. (arrivals per worker, moved robots)."""
        count = self._pool.count
        none = ([[] for _ in range(count)], np.zeros(0, dtype=int))
        owner, moving = self._next_owners(self._k)
        if len(moving) == 0:
            return none
        if self._sleep is not None:
            self._sleep.forget(moving)
        old_w = self._worker_of[self._owner[moving]]
        replies = self._pool.call_all("leave", [(moving[old_w == w].tolist(),) for w in range(count)])
        states = {r: s for reply in replies for r, s in reply.items()}
        loads = [[] for _ in range(count)]
        for i in moving.tolist():
            loads[self._worker_of[owner[i]]].append((i, int(owner[i]), states[i]))
        self._owner = owner
        self._handovers += len(moving)
        self._members = [np.flatnonzero(owner == c) for c in range(self._k)]
        return loads, moving

    def _jobs(self, i, j, first, polled: bool, use_global: bool) -> tuple[list[dict], list[set[int]]]:
        """The period's job for every worker (with its share of `round_schedule`'s rounds), and
        for each worker the robots of other workers whose poses its ghosts need."""
        loads, forced, changed, wl, wr, wake, sleep = self._pending
        count, own, ws = self._pool.count, self._owner, self._worker_of
        needs = ghost_needs(i, j, first, own, self._k)
        exports = [{} for _ in range(count)]
        imports = [set() for _ in range(count)]
        links = []
        for c, need in enumerate(needs):
            for r, s0 in need.items():
                links.append((c, int(own[r]), s0))
                src = ws[own[r]]
                if src != ws[c]:
                    imports[ws[c]].add(r)
                    exports[src][r] = min(s0, exports[src].get(r, s0))
        rounds = round_schedule(list(range(self._k)), links, self.substeps, dict(enumerate(ws.tolist())))
        at0 = {r for need in needs for r, s0 in need.items() if s0 == 0}
        com0 = {r: (self._com_pos[r].tolist(), self._com_quat[r].tolist()) for r in sorted(at0)}
        step0 = self._steps + 1
        jobs = []
        for w in range(count):
            clients = np.flatnonzero(ws == w)
            f = forced[ws[own[forced]] == w]
            t = changed[ws[own[changed]] == w]
            mine = [wake[ws[own[wake]] == w].tolist(), sleep[ws[own[sleep]] == w].tolist()]
            here = ws[own[i]] == w if polled else np.zeros(len(i), dtype=bool)
            jobs.append({
                "loads": loads[w],
                "forced": (f.tolist(), self._sent[0][f].tolist(), self._sent[1][f].tolist()),
                "targets": (t.tolist(), wl[t].tolist(), wr[t].tolist()),
                "activation": (mine[0], mine[1], self._sleep.threshold if self._sleep else 0.0),
                "needs": {int(c): needs[c] for c in clients if needs[c]},
                "src": {r: int(own[r]) for c in clients for r in needs[c]},
                "pairs": list(zip(i[here].tolist(), j[here].tolist(), first[here].tolist())),
                "com0": {r: com0[r] for c in clients for r in needs[c] if r in com0},
                "exports": sorted(exports[w].items()),
                "rounds": [[(c, k) for c, k in order if ws[c] == w] for order in rounds],
                "substeps": self.substeps, "step0": step0, "tol": self.settings.contact_tolerance,
                "global": use_global, "polled": polled})
        return jobs, imports

    def _run_physics(self) -> None:
        if not self._parallel:
            return super()._run_physics()
        mode, pool = self.settings.contact_polling, self._pool
        i, j, first = self._candidate_pairs()
        use_global = mode == "physics-global" or (
            mode == "physics" and prefer_global(len(i), first, self._n, self._k, self.substeps))
        polled = mode != "control" and not use_global
        jobs, imports = self._jobs(i, j, first, polled, use_global)
        for w, job in enumerate(jobs):
            pool.send(w, "period", job)
        for _ in range(len(jobs[0]["rounds"]) - 1):
            poses = {}
            for w in range(pool.count):
                poses.update(pool.receive(w, "poses"))
            for conn, wanted in zip(pool.conns, imports):
                conn.send({key: pose for key, pose in poses.items() if key[1] in wanted})
        replies = [pool.receive(w) for w in range(pool.count)]
        seen: dict[tuple[int, int], int] = {}
        for reply in replies:
            for a, b, s in reply["hits"]:
                if seen.get((a, b), s) >= s:
                    seen[(a, b)] = s
            for r, body in reply["arrived"].items():
                self._bodies[r] = body
        start = self._pos
        self._take_states([r["state"] for r in replies])
        self._read_poses()
        self._finish_period(seen, start, polled)

    def _safety_net(self, seen: dict[tuple[int, int], int], step: int) -> None:
        """One global query in every client, then the exact check of pairs across clients
        (`ContactSensing._safety_net`, run in the workers)."""
        if not self._parallel:
            return super()._safety_net(seen, step)
        pool = self._pool
        for hits in pool.call_all("poll", [(step,)] * pool.count):
            for a, b, s in hits:
                seen.setdefault((a, b), s)
        reach = 2.0 * (self.profile.r_body + float(self._lean().max())) + 0.01
        ij = self._kdtree().query_pairs(reach, output_type="ndarray")
        own = self._owner
        items = [[] for _ in range(pool.count)]
        for a, b in ij[own[ij[:, 0]] != own[ij[:, 1]]].tolist():
            if (a, b) not in seen:
                items[self._worker_of[own[a]]].append(
                    (a, b, self._com_pos[b].tolist(), self._com_quat[b].tolist()))
        if any(items):
            for hits in pool.call_all("cross", [(it,) for it in items]):
                for a, b in hits:
                    seen[(a, b)] = step

    def close(self) -> None:
        self._stop_pool()
        super().close()
