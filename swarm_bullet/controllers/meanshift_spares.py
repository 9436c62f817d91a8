"""Spare targets of the mean-shift law's improved variant (`MeanShiftParams.spare_targets`).

With more targets than robots (m > n) the law leaves m - n targets free, and it does not choose
which: free targets can end as a cut across a narrow part of the shape (a one-robot-wide strand of
the dna), splitting the held targets in pieces, and nothing a robot senses within r_s tells such a
cut from the harmless free targets at a strand's end. Every robot knows the target set Q and n
(Algorithm 1 starts every h_i at n), so every robot can compute the same static choice instead: the
law runs on the n targets nearest the centre of the target graph (targets joined at <= 1.5 x
spacing, hop distance from the target of least eccentricity), and the m - n deepest are left out.
Removing targets in order of decreasing depth never disconnects the rest (each kept target keeps
its parent, one hop shallower), so the targets the robots fill form one connected part.
"""

from __future__ import annotations

import numpy as np

from .cohesion import target_depths, target_graph


def law_targets(targets: np.ndarray, n: int, spacing: float, spare: int | None = None) -> np.ndarray:
    """Indices of the targets the law runs on: all of them when m <= n, else the n (or m - `spare`)
    shallowest in the target graph (ties to the lower index; targets outside its largest part first
    to go), in index order."""
    Q = np.asarray(targets, dtype=float)
    m = len(Q)
    keep_count = n if spare is None else max(n, m - spare)
    if m <= keep_count:
        return np.arange(m)
    depth = target_depths(target_graph(Q, spacing)).astype(float)
    depth[depth < 0] = np.inf
    order = np.lexsort((np.arange(m), depth))
    return np.sort(order[:keep_count])
