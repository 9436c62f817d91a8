"""Helpers shared by the shape tests: connectivity, spacing, the outline's region, SVG files."""

from __future__ import annotations

import math

import numpy as np
import shapely
from scipy.spatial import cKDTree
from shapely.geometry import Polygon

from swarm_bullet import metrics
from swarm_bullet.shapes import Shape

SVG_NS = 'xmlns="http://www.w3.org/2000/svg" xmlns:xlink="http://www.w3.org/1999/xlink"'


def components(points: np.ndarray, radius: float) -> int:
    return metrics.components(points, radius)[0]


def min_distance(points: np.ndarray) -> float:
    if len(points) < 2:
        return math.inf
    d, _ = cKDTree(points).query(points, 2)
    return float(d[:, 1].min())


def region_of(shape: Shape):
    """The region whose rings are the outline, combined even-odd (holes)."""
    geom = Polygon()
    for ring in shape.outline:
        geom = geom.symmetric_difference(shapely.make_valid(Polygon(ring)))
    return geom


def assert_valid(shape: Shape, n: int, spacing: float, centred: bool = True) -> None:
    t = shape.targets
    assert isinstance(shape, Shape)
    assert t.shape == (n, 2)
    assert np.isfinite(t).all()
    assert shape.spacing == spacing
    assert min_distance(t) >= spacing - 1e-9
    assert components(t, 1.5 * spacing) == 1
    if centred:
        # centring rule: the MEAN of the targets is the origin
        assert np.abs(t.mean(axis=0)).max() <= 1e-9 * max(1.0, np.abs(t).max())


def assert_inside(shape: Shape, tol: float = 1e-9) -> None:
    region = region_of(shape)
    d = shapely.distance(region, shapely.points(shape.targets))
    assert (d <= tol).all(), f"{(d > tol).sum()} targets outside the outline"


def write_svg(tmp_path, body: str, attrs: str = "", name: str = "s.svg"):
    path = tmp_path / name
    path.write_text(f"<svg {SVG_NS} {attrs}>{body}</svg>")
    return str(path)
