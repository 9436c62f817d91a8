"""The order of a control period's physics steps across the region clients of the bullet world.

A ghost in client a stands for a robot of client b from the first physics step s0 at which the
pair could touch (`bullet_regions.GhostPool`); before a's step k >= s0 it is put where its robot is
after b's step k - 1. That is the only thing that ties one client's steps to another's: the pair
queries and the global contact query of a step look into one client only. So client a may take
its step k as soon as every client b it holds a ghost of from step s0 <= k has taken its step
k - 1, whatever else has run, provided b's poses after each step are kept until a needs them
(`SourcePoses`). Every client then gets the same pybullet calls with the same arguments in the
same order as when all clients go step by step together: the physics is the same bit for bit.

Why the order matters: stepping twelve clients of 84 robots round-robin (step k of every client
before step k + 1) costs about 1.5 times as much as the same physics stepped one client's period
at a time (docs/physics.md, the CPU caches). `step_schedule` lets each client run as many steps
in a row as its ghosts allow: up to the first step at which it needs a pose another client has not
reached yet. With worker processes (`bullet_host`) a worker learns of another's steps only when
they exchange poses; `round_schedule` splits the period into rounds, each worker's clients going
as far as the poses known allow in each, with one exchange between two rounds. `PeriodSteps` is
the loop that takes a schedule's steps, in one process and in a worker alike.
"""

from __future__ import annotations

from .bullet_engine import p


def round_schedule(clients: list[int], links: list[tuple[int, int, int]], substeps: int,
                   group: dict | None = None) -> list[list[tuple[int, int]]]:
    """The period's physics steps as rounds of (client, step), when the clients are split into
    groups (``group[c]``, the worker processes) that learn of one another's steps only between
    rounds; with no ``group``, one group and one round (`step_schedule`).

    ``links``: (a, b, s0) for each ghost in client a of a robot of client b, needed from step s0
    on. Client a takes step k only after every b with a link (a, b, s0 <= k) took step k - 1 (step
    0 needs no other client: its ghosts stand where the last period left their robots); a b of
    another group counts as having taken the steps it had taken when the round began. Greedy: in
    each round the clients in turn, each as far as it may go, until none can go on. It never
    stalls, and after round t every client has taken at least t + 1 steps (the clients with the
    fewest steps may always take their next one), so there are at most ``substeps`` rounds.
    """
    if not links:      # nothing ties the clients: each takes its whole period in turn (the greedy order)
        return [[(c, k) for c in clients for k in range(substeps)]]
    first: dict[tuple[int, int], int] = {}      # (a, b): the first step a needs b's poses at
    for a, b, s0 in links:
        s0 = max(int(s0), 1)
        first[(a, b)] = min(first.get((a, b), s0), s0)
    near: dict[int, list[tuple[int, int]]] = {c: [] for c in clients}     # b in a's group
    far: dict[int, list[tuple[int, int]]] = {c: [] for c in clients}      # b in another group
    for (a, b), s0 in first.items():
        (near if group is None or group[a] == group[b] else far)[a].append((s0, b))
    done = dict.fromkeys(clients, 0)
    rounds: list[list[tuple[int, int]]] = []
    total, taken = len(clients) * substeps, 0
    while taken < total:
        known = dict(done)          # what each group knows of the others' steps this round
        order: list[tuple[int, int]] = []
        moved = True
        while moved:
            moved = False
            for c in clients:
                k, mine, theirs = done[c], near[c], far[c]
                while (k < substeps and all(done[b] >= k for s0, b in mine if s0 <= k)
                       and all(known[b] >= k for s0, b in theirs if s0 <= k)):
                    order.append((c, k))
                    k += 1
                moved |= k > done[c]
                done[c] = k
        taken += len(order)
        rounds.append(order)
    return rounds


def step_schedule(clients: list[int], links: list[tuple[int, int, int]], substeps: int) -> list[tuple[int, int]]:
    """The period's physics steps as (client, step) in the order to take them, in one process:
    each client as many steps in a row as its ghosts allow (`round_schedule` with one group)."""
    return [step for order in round_schedule(clients, links, substeps) for step in order]


def poll_pairs(active: list[tuple], tol: float) -> tuple[list[tuple[int, int]], list[tuple]]:
    """One physics step's pair queries: of the ``active`` pairs (i, j, body of i, body of j or of its
    ghost, client), the (i, j) whose bodies touch within ``tol``, and the pairs still to poll."""
    get = p.getContactPoints
    hits, keep = [], []
    for pair in active:
        for pt in get(pair[2], pair[3], physicsClientId=pair[4]):    # usually none: bodies apart
            if pt[8] <= tol:
                hits.append((pair[0], pair[1]))
                break
        else:
            keep.append(pair)
    return hits, keep


class SourcePoses:
    """The poses of the robots that ghosts stand for, after each physics step of their clients.

    ``ghosts``: (first step, source client, source body, ...) for each ghost (or each robot whose
    poses another worker's ghosts need). ``after_step(c, k, get)`` records, once client c has taken
    step k, the pose (``get(body, physicsClientId=c)``) of each of its robots some ghost needs
    before step k + 1; ``pose(source client, body, k)`` is then the pose a ghost takes before step
    k (k >= 1). ``recorded(start)``: the poses recorded since the ``start``-th, to send to another
    worker, which ``take``s them.
    """

    def __init__(self, ghosts: list[tuple], substeps: int) -> None:
        first: dict[tuple[int, int], int] = {}
        for s0, src, body, *_ in ghosts:
            key = (src, body)
            first[key] = min(first.get(key, substeps), max(int(s0), 1))
        self._wanted: dict[int, list[tuple[int, int]]] = {}
        for (src, body), s0 in sorted(first.items()):
            self._wanted.setdefault(src, []).append((s0, body))
        self._poses: dict[tuple[int, int, int], tuple] = {}
        self._log: list[tuple[int, int, int]] = []
        self._last = substeps - 1

    def after_step(self, cid: int, k: int, get) -> None:
        """Record, after client ``cid``'s step k, the poses its ghosts' robots have for step k + 1."""
        wanted = self._wanted.get(cid)
        if not wanted or k >= self._last:
            return
        for s0, body in wanted:
            if s0 <= k + 1:
                key = (cid, body, k + 1)
                self._poses[key] = get(body, physicsClientId=cid)
                self._log.append(key)

    def wants_poses(self) -> bool:
        """Whether any pose is to be recorded this period (no ghost: none)."""
        return bool(self._wanted)

    def pose(self, src: int, body: int, k: int) -> tuple:
        return self._poses[(src, body, k)]

    def recorded(self, start: int) -> dict[tuple[int, int, int], tuple]:
        return {key: self._poses[key] for key in self._log[start:]}

    def count(self) -> int:
        return len(self._log)

    def take(self, poses: dict[tuple[int, int, int], tuple]) -> None:
        self._poses.update(poses)


class PeriodSteps:
    """One control period's physics steps of some clients, in a given order, with their ghosts and
    pair queries: the loop shared by the one-process world (`ContactSensing._step_clients`) and a
    worker (`bullet_host.RegionHost`).

    Clients are named by keys; ``cids[key]`` is the pybullet client. ``ghosts``: (first step,
    source client, source body, key, ghost body, pose before step 0), sorted by first step; before
    step k >= 1 a ghost stands where `SourcePoses` says its robot was after its client's step
    k - 1. ``pairs``: (first step, key, (i, j, body of i, body of j or of its ghost, pybullet
    client)), sorted by first step; a pair is queried after every step from its first until it
    touches (once per period). With ``poll_global(key, step)`` (a list of (i, j)) a global query
    per client and step replaces the pair queries. ``run(order)`` takes the steps (key, k) and
    returns the contacts seen as (i, j, step0 + k).
    """

    def __init__(self, cids: dict, ghosts: list[tuple], pairs: list[tuple], sources: SourcePoses, get,
                 tol: float, step0: int, poll_global=None) -> None:
        self.cids, self.sources, self.get = cids, sources, get
        self.tol, self.step0, self.poll_global = tol, step0, poll_global
        self.ghosts: dict = {c: [] for c in cids}
        self.pairs: dict = {c: [] for c in cids}
        for g in ghosts:
            self.ghosts[g[3]].append(g)
        for s0, c, pair in pairs:
            self.pairs[c].append((s0, pair))
        self.placed: dict = {c: [] for c in cids}
        self.active: dict = {c: [] for c in cids}
        self.next_ghost = dict.fromkeys(cids, 0)
        self.next_pair = dict.fromkeys(cids, 0)

    def run(self, order: list[tuple[int, int]]) -> list[tuple[int, int, int]]:
        step_sim, reset = p.stepSimulation, p.resetBasePositionAndOrientation
        sources, get, step0, poll_global = self.sources, self.get, self.step0, self.poll_global
        cids, ghosts, placed, next_ghost = self.cids, self.ghosts, self.placed, self.next_ghost
        pairs, active, next_pair = self.pairs, self.active, self.next_pair
        hits: list[tuple[int, int, int]] = []
        record = sources.wants_poses()
        for c, k in order:
            cid, todo, here = cids[c], ghosts[c], placed[c]
            while next_ghost[c] < len(todo) and todo[next_ghost[c]][0] <= k:
                here.append(todo[next_ghost[c]])
                next_ghost[c] += 1
            for _, src, body, _, ghost, start in here:
                reset(ghost, *(start if k == 0 else sources.pose(src, body, k)), physicsClientId=cid)
            step_sim(physicsClientId=cid)
            if record:
                sources.after_step(c, k, get)
            if poll_global is not None:
                hits += [(i, j, step0 + k) for i, j in poll_global(c, step0 + k)]
                continue
            # pairs that could touch from this step on join the polled set; a pair seen this
            # period leaves it (one contact per pair per period)
            queue, act = pairs[c], active[c]
            while next_pair[c] < len(queue) and queue[next_pair[c]][0] <= k:
                act.append(queue[next_pair[c]][1])
                next_pair[c] += 1
            if act:
                found, active[c] = poll_pairs(act, self.tol)
                hits += [(i, j, step0 + k) for i, j in found]
        return hits
