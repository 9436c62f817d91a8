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
reached yet.
"""

from __future__ import annotations


def step_schedule(clients: list[int], links: list[tuple[int, int, int]], substeps: int) -> list[tuple[int, int]]:
    """The period's physics steps as (client, step) in the order to take them.

    ``links``: (a, b, s0) for each ghost in client a of a robot of client b, needed from step s0
    on. Client a takes step k only after every b with a link (a, b, s0 <= k) took step k - 1 (step
    0 needs no other client: its ghosts stand where the last period left their robots). Greedy:
    the clients in turn, each as far as it may go, until all have taken ``substeps`` steps. It
    never stalls: the client with the fewest steps taken may always take its next one.
    """
    waits: dict[int, list[tuple[int, int]]] = {c: [] for c in clients}
    for a, b, s0 in links:
        waits[a].append((max(int(s0), 1), b))
    done = dict.fromkeys(clients, 0)
    order: list[tuple[int, int]] = []
    total = len(clients) * substeps
    while len(order) < total:
        for c in clients:
            k = done[c]
            need = waits[c]
            while k < substeps and all(done[b] >= k for s0, b in need if s0 <= k):
                order.append((c, k))
                k += 1
            done[c] = k
    return order


class SourcePoses:
    """The poses of the robots that ghosts stand for, after each physics step of their clients.

    ``ghosts``: the period's ghosts as (first step, source client, source body, client, ghost,
    robot). ``after_step(cid, k, get)`` records, once client cid has taken step k, the pose of each
    of its robots some ghost needs before step k + 1; ``pose(source client, body, k)`` is then the
    pose a ghost takes before step k (k >= 1).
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
        self._last = substeps - 1

    def after_step(self, cid: int, k: int, get) -> None:
        """Record, after client ``cid``'s step k, the poses its ghosts' robots have for step k + 1."""
        wanted = self._wanted.get(cid)
        if not wanted or k >= self._last:
            return
        for s0, body in wanted:
            if s0 <= k + 1:
                self._poses[(cid, body, k + 1)] = get(body, physicsClientId=cid)

    def pose(self, src: int, body: int, k: int) -> tuple:
        return self._poses[(src, body, k)]
