"""What "go to the nearest free target" can reach at best: an idealised greedy fill over the efficiency
benchmark's trials, as a reference for the assignment-free law.

    python benchmarks/greedy_reference.py                  # the 140 trials of efficiency.py, three disciplines
    python benchmarks/greedy_reference.py --quick          # one trial per family at n = 50 (a few seconds)

The same shapes, sizes, seeds and "around" starts as `benchmarks/efficiency.py`. The robots here have
what the law's robots lack: they pass through each other (no bodies, no avoidance), and every robot knows
at every step which targets of the whole shape are still free. Each robot not yet settled flies straight
at v_max (dt 0.1 s) toward a free target; it settles when it reaches one that nobody has settled on
(robots arriving in the same step: the lower index). Three ways to pick the target:

- chase: the nearest free target (several robots may chase one; the losers pick again next step);
- local: the nearest free target whose nearest unsettled robot is not another robot within r_s = 1.7 m
  of it (a rule a robot could apply to what it senses, were the whole free set known);
- unique: a greedy matching every step (the closest robot-target pair first, then the closest of the
  rest: iterated mutual nearest pairs), so no two robots chase one target; this needs global coordination.

Prints per family and overall the median and worst M2 / bound ("bound" = the bottleneck time,
`metrics.bottleneck_time(P0, Q, v_max, 0.05)`), then the median M2 in seconds on the goal cells of
issue 13 (dna and forbidden at n = 50 and 350, seeds 0-19), then one JSON line.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np
from scipy.spatial import cKDTree

DISCIPLINES = ("chase", "local", "unique")


def choose(P: np.ndarray, Q: np.ndarray, free: np.ndarray, how: str, r_s: float) -> np.ndarray:
    """The target each robot of P heads for this step (indices into Q), among the `free` ones."""
    k_near = min(len(free), 8)
    d, c = cKDTree(Q[free]).query(P, k=k_near)
    d, c = d.reshape(len(P), k_near), free[c.reshape(len(P), k_near)]
    if how == "chase":
        return c[:, 0]
    if how == "local":
        _, owner = cKDTree(P).query(Q[c])                                   # nearest robot to each candidate
        mine = np.arange(len(P))[:, None]
        sensed = np.hypot(*(P[owner] - P[:, None, :]).transpose(2, 0, 1)) <= r_s
        ok = (owner == mine) | ~sensed
        ok[:, -1] |= ~ok.any(axis=1)                                        # none left: the last candidate
        return c[np.arange(len(P)), ok.argmax(axis=1)]
    pick = np.full(len(P), -1)                                               # "unique": iterated mutual nearest
    open_t = np.ones(len(Q), bool)
    open_t[np.setdiff1d(np.arange(len(Q)), free)] = False
    while (pick < 0).any() and open_t.any():
        rest = (pick < 0).nonzero()[0]
        avail = open_t.nonzero()[0]
        _, t = cKDTree(Q[avail]).query(P[rest])
        t = avail[np.atleast_1d(t)]
        _, r = cKDTree(P[rest]).query(Q[t])
        mutual = rest[np.atleast_1d(r)] == rest
        pick[rest[mutual]] = t[mutual]
        open_t[t[mutual]] = False
    pick[pick < 0] = c[pick < 0, 0]
    return pick


def greedy_m2(Q: np.ndarray, P0: np.ndarray, how: str, v_max: float = 2.0, dt: float = 0.1, r_s: float = 1.7,
              timeout: float = 400.0) -> float:
    """Simulated time until every robot has settled on a distinct target (module doc)."""
    P = np.array(P0, float)
    taken = np.zeros(len(Q), bool)
    done = np.zeros(len(P), bool)
    steps, reach = 0, v_max * dt
    while not done.all() and steps * dt < timeout:
        idx = (~done).nonzero()[0]
        k = choose(P[idx], Q, (~taken).nonzero()[0], how, r_s)
        to = Q[k] - P[idx]
        dist = np.hypot(to[:, 0], to[:, 1])
        P[idx] += to * (np.minimum(dist, reach) / np.maximum(dist, 1e-12))[:, None]
        arrived = (dist <= reach + 1e-9).nonzero()[0]
        targets, first = np.unique(k[arrived], return_index=True)           # the lowest index per target
        fresh = ~taken[targets]
        taken[targets[fresh]] = True
        done[idx[arrived[first[fresh]]]] = True
        steps += 1
    return steps * dt


def make_parser() -> argparse.ArgumentParser:
    """The command line (tests/test_doc_commands.py parses the documented commands with it)."""
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--seeds", type=int, default=20, help="seeds per family (default 20)")
    ap.add_argument("--quick", action="store_true", help="one trial per family at n = 50, no goal cells")
    return ap


def main(argv=None) -> int:
    import efficiency as eff
    from swarm_bullet.metrics import bottleneck_time
    from swarm_bullet.placement import start_positions
    from swarm_bullet.shapes import make_shape

    ap = make_parser()
    args = ap.parse_args(argv)
    seeds = 1 if args.quick else args.seeds
    sizes = (50,) if args.quick else eff.SIZES
    out: dict = {"benchmark": "greedy_reference", "seeds": seeds, "families": {}, "goal_cells": {}}
    ratios = {how: [] for how in DISCIPLINES}
    print(f"{'family':<10}" + "".join(f"{how + ' median':>15}{'worst':>7}" for how in DISCIPLINES))
    for fam in eff.FAMILIES:
        rows = []
        for s in range(seeds):
            n = sizes[s % len(sizes)]
            Q = np.asarray(eff._targets(fam, n, s)[0], float)
            P0, _ = start_positions(Q, n, s, "around")
            bound = bottleneck_time(P0, Q, 2.0, eff.TOLERANCE)
            rows.append([greedy_m2(Q, P0, how) / bound for how in DISCIPLINES])
        rows = np.array(rows)
        out["families"][fam] = {how: {"median": round(float(np.median(rows[:, c])), 2),
                                      "worst": round(float(rows[:, c].max()), 1)} for c, how in enumerate(DISCIPLINES)}
        for c, how in enumerate(DISCIPLINES):
            ratios[how].extend(rows[:, c])
        print(f"{fam:<10}" + "".join(f"{np.median(rows[:, c]):>15.2f}{rows[:, c].max():>7.1f}"
                                     for c in range(len(DISCIPLINES))))
    out["overall"] = {how: {"median": round(float(np.median(v)), 2), "worst": round(float(np.max(v)), 1)}
                      for how, v in ratios.items()}
    print(f"{'overall':<10}" + "".join(f"{np.median(v):>15.2f}{np.max(v):>7.1f}" for v in ratios.values()))
    if not args.quick:
        print("\ngoal cells (median M2 in s, seeds 0-%d):" % (seeds - 1))
        for shape in ("dna", "forbidden"):
            for n in (50, 350):
                Q = np.asarray(make_shape(shape, n, 1.0).targets, float)
                m2 = np.array([[greedy_m2(Q, start_positions(Q, n, s, "around")[0], how) for how in DISCIPLINES]
                               for s in range(seeds)])
                cell = {how: round(float(np.median(m2[:, c])), 2) for c, how in enumerate(DISCIPLINES)}
                out["goal_cells"][f"{shape} {n}"] = cell
                print(f"  {shape:<10}{n:>5}  " + "  ".join(f"{how} {v:.2f}" for how, v in cell.items()))
    print(json.dumps(out))
    return 0


if __name__ == "__main__":
    sys.path.insert(0, str(Path(__file__).resolve().parent))
    from pool import run_main
    run_main(main)
