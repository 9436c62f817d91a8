"""How close the formation law comes to the physical bound, over a broad set of shapes it generates itself.

    python benchmarks/efficiency.py                          # 7 families x 20 seeds, n cycling 50..350
    python benchmarks/efficiency.py --quick                  # one small trial per family (a few seconds)
    python benchmarks/efficiency.py --seeds 5 --n 200        # fewer, or one size
    python benchmarks/efficiency.py --families spiral,comb --params '{"shift_angle": 0}'   # an ablation
    python benchmarks/efficiency.py --grid                   # every n for every seed (5x the trials)

Families (each seed draws its own member; the shapes are built by `swarm_bullet.shapes.make_shape`):

- fig5: the paper's four shapes (star, forbidden, crossed-arrow, dna);
- letters: random strings of 1-5 letters and digits (`text:...`);
- spiral: one-robot-wide square spirals (arms two or three lattice steps apart);
- comb: a one-robot-wide spine with one-robot-wide teeth of random length;
- maze: a random spanning tree of one-robot-wide corridors;
- dumbbell: two discs joined by a bridge one or two robots wide;
- holes: rectangles and discs with two to five holes (a JSON polygon).

The one-robot-wide families are written as CSV target lists (exact lattice points, spacing 1 m) to a
temporary folder, the holes as JSON polygons. By default each seed s runs at n = N[s mod len(N)]
(N = 50, 125, 200, 275, 350), so 20 seeds cover every n four times; `--grid` runs every n for every seed.

Each trial is the package's kinematic setting (as `swarm_bullet.runner` runs it, without the
recording): start "around", dt 0.1 s, the paper-sim preset, a run ends when every robot is within
5 cm of a distinct target (M2) or at the timeout. "bound" is `metrics.bottleneck_time(P0, Q, v_max,
0.05)`, the time the slowest robot of the best one-to-one assignment needs at full speed, the
physical lower bound on M2. For each trial the benchmark also records when 90 % and n - 1 of the
robots were on targets, so the worst trials show where the time goes: reaching most targets, or the tail.

Prints per family and overall: converged / total, median and worst M2 / bound, median M2; then the
worst trials; then one JSON line.
"""

from __future__ import annotations

import argparse
import json
import os
import string
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from pool import map_jobs  # benchmarks/pool.py

FIG5 = ("star", "forbidden", "crossed-arrow", "dna")
FAMILIES = ("fig5", "letters", "spiral", "comb", "maze", "dumbbell", "holes")
SIZES = (50, 125, 200, 275, 350)
TOLERANCE = 0.05                                  # m, the M2 test (the scenario default)


# ------------------------------------------------------------------------------------------ shapes

def _centred(cells) -> np.ndarray:
    pts = np.asarray(sorted(set(map(tuple, cells))), dtype=float)
    return pts - np.round(pts.mean(axis=0))


def _orient(pts: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """A random quarter turn and mirror (lattice points stay lattice points)."""
    pts = np.rot90(np.eye(2), int(rng.integers(4))) @ pts.T
    if rng.random() < 0.5:
        pts[0] = -pts[0]
    return pts.T


def spiral_cells(n: int, gap: int) -> list[tuple[int, int]]:
    """The first n cells of a square spiral walked outward, arms `gap` lattice steps apart (one robot wide)."""
    cells, x, y = [(0, 0)], 0, 0
    dirs = ((1, 0), (0, 1), (-1, 0), (0, -1))
    k = 0
    while len(cells) < n:
        length = gap * (k // 2 + 1)
        dx, dy = dirs[k % 4]
        for _ in range(length):
            x, y = x + dx, y + dy
            cells.append((x, y))
        k += 1
    return cells[:n]


def comb_cells(n: int, pitch: int, tooth: int) -> list[tuple[int, int]]:
    """A spine along x with a tooth of `tooth` cells every `pitch` cells, cut after n cells (connected)."""
    cells, x = [], 0
    while len(cells) < n:
        cells.append((x, 0))
        if x % pitch == 0:
            cells.extend((x, y) for y in range(1, tooth + 1))
        x += 1
    return cells[:n]


def maze_cells(n: int, rng: np.random.Generator) -> list[tuple[int, int]]:
    """A random spanning tree of corridors (cells at even lattice points, passages between), grown by
    randomised depth-first search; its first n cells in breadth-first order from the entrance (connected)."""
    side = int(np.ceil(np.sqrt(n / 2.0))) + 1
    seen, stack, edges = {(0, 0)}, [(0, 0)], {}
    while stack:
        cx, cy = stack[-1]
        nxt = [(cx + dx, cy + dy) for dx, dy in ((1, 0), (-1, 0), (0, 1), (0, -1))
               if 0 <= cx + dx < side and 0 <= cy + dy < side and (cx + dx, cy + dy) not in seen]
        if not nxt:
            stack.pop()
            continue
        c = nxt[int(rng.integers(len(nxt)))]
        seen.add(c)
        edges.setdefault((cx, cy), []).append(c)
        edges.setdefault(c, []).append((cx, cy))
        stack.append(c)
    order, queue, visited = [], [(0, 0)], {(0, 0)}
    while queue and len(order) < n:
        cx, cy = queue.pop(0)
        order.append((2 * cx, 2 * cy))
        for c in edges.get((cx, cy), []):
            if c not in visited:
                visited.add(c)
                order.append((cx + c[0], cy + c[1]))                    # the passage cell between the two
                queue.append(c)
    return order[:n]


def _disc(k: int) -> np.ndarray:
    r = int(np.ceil(np.sqrt(k / np.pi))) + 2
    y, x = np.mgrid[-r:r + 1, -r:r + 1]
    pts = np.c_[x.ravel(), y.ravel()]
    order = np.lexsort((pts[:, 1], pts[:, 0], np.hypot(pts[:, 0], pts[:, 1])))
    return pts[order[:k]]


def dumbbell_cells(n: int, bridge: int, width: int) -> list[tuple[int, int]]:
    """Two discs joined along y = 0 by a bridge `bridge` cells long and `width` cells wide."""
    k = (n - bridge * width) // 2
    a, b = _disc(k), _disc(n - bridge * width - k)
    right = a[a[:, 1] == 0, 0].max()
    span = [(right + 1 + i, w) for i in range(bridge) for w in range(width)]
    b = b - [b[b[:, 1] == 0, 0].min() - (right + bridge + 1), 0]
    return [tuple(c) for c in a] + span + [tuple(c) for c in b]


def holes_polygon(rng: np.random.Generator) -> dict:
    """A rectangle (or a disc) with 2-5 holes that do not touch each other or the rim."""
    w, h = float(rng.uniform(1.0, 2.5)), 1.0
    if rng.random() < 0.3:
        t = np.linspace(0, 2 * np.pi, 48, endpoint=False)
        outer = np.c_[np.cos(t), np.sin(t)] * 1.0
        box = (-0.6, 0.6, -0.6, 0.6)
    else:
        outer = np.array([[-w, -h], [w, -h], [w, h], [-w, h]])
        box = (-w + 0.3, w - 0.3, -h + 0.3, h - 0.3)
    holes = []
    for _ in range(400):
        if len(holes) == int(rng.integers(2, 6)) or len(holes) == 5:
            break
        r = float(rng.uniform(0.12, 0.25))
        c = np.array([rng.uniform(box[0], box[1]), rng.uniform(box[2], box[3])])
        if np.hypot(*c) + r > 0.8 and len(outer) > 4:
            continue
        if all(np.hypot(*(c - hc)) > r + hr + 0.2 for hc, hr in holes):
            holes.append((c, r))
    t = np.linspace(0, 2 * np.pi, 16, endpoint=False)
    rings = [(c + r * np.c_[np.cos(t), np.sin(t)]).tolist() for c, r in holes]
    return {"polygon": outer.tolist(), "holes": rings}


def letters(rng: np.random.Generator) -> str:
    alphabet = string.ascii_uppercase + string.ascii_lowercase + string.digits + "&"
    return "".join(rng.choice(list(alphabet), int(rng.integers(1, 6))))


def shape_source(family: str, n: int, seed: int, folder: Path) -> tuple[str, str]:
    """(make_shape source, short description) of family member `seed` at size n."""
    rng = np.random.default_rng([seed, FAMILIES.index(family), 0xEFF])
    if family == "fig5":
        name = FIG5[seed % 4]
        return name, name
    if family == "letters":
        text = letters(rng)
        return f"text:{text}", f"text:{text}"
    if family == "holes":
        path = folder / f"holes-{seed}.json"
        poly = holes_polygon(rng)
        path.write_text(json.dumps(poly))
        return str(path), f"holes x{len(poly['holes'])}"
    if family == "spiral":
        gap = int(rng.choice([2, 3]))
        cells, what = spiral_cells(n, gap), f"spiral gap {gap}"
    elif family == "comb":
        pitch, tooth = int(rng.choice([2, 3])), int(rng.integers(4, 13))
        cells, what = comb_cells(n, pitch, tooth), f"comb pitch {pitch} teeth {tooth}"
    elif family == "maze":
        cells, what = maze_cells(n, rng), "maze"
    elif family == "dumbbell":
        bridge, width = int(rng.integers(4, 13)), int(rng.choice([1, 2]))
        cells, what = dumbbell_cells(n, bridge, width), f"dumbbell bridge {bridge}x{width}"
    else:
        raise SystemExit(f"unknown family {family!r}; known: {', '.join(FAMILIES)}")
    pts = _orient(_centred(cells), rng)
    path = folder / f"{family}-{n}-{seed}.csv"
    path.write_text("x,y\n" + "".join(f"{x:g},{y:g}\n" for x, y in pts))
    return str(path), what


# ------------------------------------------------------------------------------------------ trials

def _targets(family: str, n: int, seed: int):
    from swarm_bullet.errors import InputError
    from swarm_bullet.shapes import make_shape

    with tempfile.TemporaryDirectory() as tmp:
        source, what = shape_source(family, n, seed, Path(tmp))
        try:
            return make_shape(source, n, 1.0).targets, what
        except InputError:
            if family != "letters":
                raise
        text = source[5:]
        while len(text) > 1:                                            # too many letters for n: fewer
            text = text[:-1]
            try:
                return make_shape(f"text:{text}", n, 1.0).targets, f"text:{text}"
            except InputError:
                pass
        return make_shape("text:O", n, 1.0).targets, "text:O"


def run_trial(job: tuple) -> dict:
    """One closed-loop run; returns M2, the bound, when 90 % and n - 1 robots were on targets, min distance."""
    from scipy.spatial import cKDTree

    from swarm_bullet.controllers import CONTROLLERS, Sensed
    from swarm_bullet.metrics import (
        bottleneck_time,
        formation_complete,
        min_pair_distance,
    )
    from swarm_bullet.placement import start_positions
    from swarm_bullet.worlds.kinematic import KinematicWorld

    family, n, seed, controller, overrides, timeout, dt = job
    Q, what = _targets(family, n, seed)
    spec = CONTROLLERS[controller]
    params = spec.make_params("paper-sim", overrides)
    P0, H0 = start_positions(Q, n, seed, "around")
    world = KinematicWorld(dt)
    world.reset(P0, H0)
    rng = np.random.default_rng([seed, 0])                              # as the runner seeds stage 0
    state = spec.init(n, Q, params, rng)
    tree = cKDTree(Q)
    bound = bottleneck_time(P0, Q, params.v_max, TOLERANCE)
    t90 = t_last = m2 = None
    closest = min_pair_distance(P0)
    on = 0
    t0 = time.perf_counter()
    for k in range(int(np.ceil(timeout / dt - 1e-9)) + 1):
        P = world.positions
        on = int((tree.query(P, distance_upper_bound=TOLERANCE)[0] <= TOLERANCE).sum())
        if t90 is None and on >= 0.9 * n:
            t90 = round(k * dt, 3)
        if t_last is None and on >= n - 1:
            t_last = round(k * dt, 3)
        if formation_complete(P, Q, TOLERANCE, 1.0, None, tree):
            m2 = k * dt
            break
        if k * dt >= timeout - 1e-9:
            break
        v, state = spec.step(Sensed(P, Q, dt, k * dt), state, params, rng)
        world.step(v)
        closest = min(closest, min_pair_distance(world.positions))
    return {"family": family, "shape": what, "n": n, "seed": seed, "converged": m2 is not None,
            "m2": None if m2 is None else round(m2, 3), "bound": round(bound, 3),
            "ratio": None if m2 is None or bound <= 0 else round(m2 / bound, 3),
            "t90": t90, "t_n_minus_1": t_last, "final_on": on, "min_dist": round(closest, 4),
            "wall_s": round(time.perf_counter() - t0, 2)}


# ------------------------------------------------------------------------------------------ report

def summarise(rows: list[dict]) -> dict:
    conv = [r for r in rows if r["converged"]]
    ratio = [r["ratio"] for r in conv if r["ratio"] is not None]
    worst = max(conv, key=lambda r: r["ratio"] or 0.0) if conv else None
    return {"converged": len(conv), "total": len(rows),
            "median_ratio": round(float(np.median(ratio)), 2) if ratio else None,
            "worst_ratio": round(max(ratio), 2) if ratio else None,
            "worst": None if worst is None else f"{worst['shape']} n={worst['n']} seed={worst['seed']}",
            "median_m2_s": round(float(np.median([r["m2"] for r in conv])), 2) if conv else None,
            "min_dist_m": min(r["min_dist"] for r in rows) if rows else None}


def _fmt(v, spec=".1f"):
    return "-" if v is None else format(v, spec)


def report(rows: list[dict], families: list[str], top: int) -> dict:
    print(f"{'family':<10}{'conv':>9}{'med M2/bound':>14}{'worst':>8}{'med M2 s':>10}{'min dist':>10}  worst trial")
    table = {}
    for fam in [*families, "overall"]:
        s = summarise(rows if fam == "overall" else [r for r in rows if r["family"] == fam])
        table[fam] = s
        print(f"{fam:<10}{s['converged']:>5}/{s['total']:<3}{_fmt(s['median_ratio'], '.2f'):>14}"
              f"{_fmt(s['worst_ratio']):>8}{_fmt(s['median_m2_s']):>10}{_fmt(s['min_dist_m'], '.3f'):>10}  {s['worst'] or ''}")
    order = sorted(rows, key=lambda r: (r["converged"], -(r["ratio"] or 0.0)))[:top]
    print(f"\nworst {len(order)} trials: where the time goes (s; tail = M2 - t90)")
    print(f"{'shape':<28}{'n':>5}{'seed':>5}{'bound':>7}{'t90':>7}{'t n-1':>7}{'M2':>7}{'tail':>7}{'M2/bound':>9}")
    for r in order:
        tail = None if r["m2"] is None or r["t90"] is None else r["m2"] - r["t90"]
        m2 = _fmt(r["m2"]) if r["converged"] else f"({r['final_on']}/{r['n']})"
        print(f"{r['shape'][:27]:<28}{r['n']:>5}{r['seed']:>5}{r['bound']:>7.1f}{_fmt(r['t90']):>7}"
              f"{_fmt(r['t_n_minus_1']):>7}{m2:>7}{_fmt(tail):>7}{_fmt(r['ratio']):>9}")
    return {"families": table, "worst": order}


def make_parser() -> argparse.ArgumentParser:
    """The command line (tests/test_doc_commands.py parses the documented commands with it)."""
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--families", default=",".join(FAMILIES))
    ap.add_argument("--n", default=",".join(map(str, SIZES)), help="swarm sizes (default 50..350)")
    ap.add_argument("--seeds", type=int, default=20, help="seeds per family (default 20)")
    ap.add_argument("--grid", action="store_true", help="every n for every seed (default: n cycles with the seed)")
    ap.add_argument("--controller", default="meanshift")
    ap.add_argument("--params", default="{}", help="JSON overrides of the paper-sim preset")
    ap.add_argument("--timeout", type=float, default=200.0, help="s of simulated time per trial")
    ap.add_argument("--dt", type=float, default=0.1)
    ap.add_argument("--workers", type=int, default=min(2, os.cpu_count() or 1))
    ap.add_argument("--top", type=int, default=8, help="how many of the worst trials to break down")
    ap.add_argument("--quick", action="store_true", help="one trial per family at n = 50 (a few seconds)")
    return ap


def main(argv=None) -> int:
    ap = make_parser()
    args = ap.parse_args(argv)
    if args.quick:
        args.seeds, args.n, args.grid, args.top = 1, "50", False, 3
    families = [f for f in args.families.split(",") if f]
    for fam in families:
        if fam not in FAMILIES:
            raise SystemExit(f"unknown family {fam!r}; known: {', '.join(FAMILIES)}")
    ns = [int(x) for x in args.n.split(",")]
    overrides = json.loads(args.params)
    pairs = [(n, s) for s in range(args.seeds) for n in ns] if args.grid else \
        [(ns[s % len(ns)], s) for s in range(args.seeds)]
    jobs = [(f, n, s, args.controller, overrides, args.timeout, args.dt) for f in families for n, s in pairs]
    t0 = time.perf_counter()
    rows = map_jobs(run_trial, jobs, args.workers)
    wall = time.perf_counter() - t0
    out = report(rows, families, args.top)
    print(f"\n{len(rows)} trials, wall time {wall:.1f} s with {args.workers} worker(s)")
    print(json.dumps({"benchmark": "efficiency", "controller": args.controller, "params": overrides,
                      "seeds": args.seeds, "n": ns, "grid": args.grid, "wall_s": round(wall, 1), **out,
                      "trials": rows}))
    return 0


if __name__ == "__main__":
    sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
    from pool import run_main
    run_main(main)
