"""make_shape: exact n, spacing, connectivity, centring, every source form and every input error."""

from __future__ import annotations

import json
import math
import time

import numpy as np
import pytest
import shapely
from hypothesis import given, settings
from hypothesis import strategies as st
from PIL import Image, ImageDraw
from scipy.spatial import cKDTree
from shapely.geometry import Polygon

from swarm_bullet.data import data_dir
from swarm_bullet.errors import InputError
from swarm_bullet.shapes import BUILTIN_SHAPES, Shape, describe_forms, make_shape

from shape_helpers import assert_inside, assert_valid, region_of, write_svg

PAPER_SHAPES = ("star", "forbidden", "crossed-arrow", "dna")


# ---- built-ins -----------------------------------------------------------------------------------


def test_builtin_names_are_distinct_shapes() -> None:
    # every built-in name is accepted and draws its own region: no two names give the same targets
    assert set(PAPER_SHAPES) <= set(BUILTIN_SHAPES)
    regions = {name: region_of(make_shape(name, 60, 1.0)) for name in BUILTIN_SHAPES}
    names = list(regions)
    for i, a in enumerate(names):
        for b in names[i + 1:]:
            ra, rb = regions[a], regions[b]
            overlap = ra.intersection(rb).area / ra.union(rb).area
            assert overlap < 0.9, (a, b, overlap)


@pytest.mark.parametrize("n", [10, 50, 200, 350, 777])
@pytest.mark.parametrize("name", BUILTIN_SHAPES)
def test_builtin_exact_n_spacing_connected_centred_inside(name: str, n: int) -> None:
    shape = make_shape(name, n, 1.0)
    assert_valid(shape, n, 1.0)
    assert shape.source == name
    assert shape.outline and all(r.shape[1] == 2 and np.allclose(r[0], r[-1]) for r in shape.outline)
    assert_inside(shape)


@pytest.mark.parametrize("name", BUILTIN_SHAPES)
@pytest.mark.parametrize("n", [1, 2, 3])
def test_builtin_tiny_n(name: str, n: int) -> None:
    assert_valid(make_shape(name, n, 1.0), n, 1.0)


@pytest.mark.parametrize("spacing", [0.25, 0.6, 3.0])
def test_spacing_scales_the_shape(spacing: float) -> None:
    base = make_shape("forbidden", 200, 1.0).targets
    shape = make_shape("forbidden", 200, spacing)
    assert_valid(shape, 200, spacing)
    assert np.allclose(shape.targets, base * spacing, atol=1e-9 * spacing)


def test_builtins_on_the_square_lattice() -> None:
    t = make_shape("star", 200, 0.5).targets
    d = (t - t[0]) / 0.5
    assert np.allclose(d, np.round(d), atol=1e-9)


@settings(max_examples=25, deadline=None)
@given(name=st.sampled_from(BUILTIN_SHAPES), n=st.integers(1, 400),
       spacing=st.floats(0.1, 5.0, allow_nan=False, allow_infinity=False))
def test_builtin_any_n(name: str, n: int, spacing: float) -> None:
    assert_valid(make_shape(name, n, spacing), n, spacing)


def test_deterministic() -> None:
    for source, n in (("dna", 350), ("text:RAL", 24), ("text:R", 10), ("text:AL", 120), ("example_mask.png", 80)):
        a, b = make_shape(source, n, 0.6), make_shape(source, n, 0.6)
        assert np.array_equal(a.targets, b.targets), source
        assert len(a.outline) == len(b.outline)


def test_forbidden_2000_is_fast() -> None:
    make_shape("forbidden", 50, 1.0)   # warm imports
    t0 = time.perf_counter()
    shape = make_shape("forbidden", 2000, 1.0)
    elapsed = time.perf_counter() - t0
    assert_valid(shape, 2000, 1.0)
    assert elapsed < 2.0, elapsed


def test_name_is_case_and_underscore_tolerant() -> None:
    a = make_shape("Crossed_Arrow", 50)
    b = make_shape("crossed-arrow", 50)
    assert np.array_equal(a.targets, b.targets)


def test_targets_read_only() -> None:
    t = make_shape("star", 20).targets
    with pytest.raises(ValueError):
        t[0, 0] = 5.0


def test_describe_forms_lists_names_and_forms() -> None:
    text = describe_forms()
    for name in BUILTIN_SHAPES:
        assert name in text
    for form in ("text:", ".png", ".svg", ".json", '"holes"', ".csv", "x,y"):
        assert form in text


# ---- text ----------------------------------------------------------------------------------------


@pytest.mark.parametrize("letter", ["R", "A", "L"])
def test_paper_letters_with_ten_robots(letter: str) -> None:
    shape = make_shape(f"text:{letter}", 10, 0.6)
    assert_valid(shape, 10, 0.6)
    t = shape.targets
    ring = np.vstack(shape.outline)
    # the targets span the letter (not a blob in one corner of it)
    span = np.ptp(t, axis=0) / np.ptp(ring, axis=0)
    assert (span > 0.6).all(), span
    # letters sized like the paper's arena (4 m x 5 m), not a speck or a stadium
    assert 1.0 < np.ptp(t[:, 1]) < 4.0


def test_letter_features_at_ten() -> None:
    a = make_shape("text:A", 10, 0.6).targets
    top = a[np.argmax(a[:, 1])]
    assert abs(top[0] - np.median(a[:, 0])) < 0.35        # apex centred
    lo, hi = a[:, 1].min(), a[:, 1].max()
    mid = a[(a[:, 1] > lo + 0.15 * (hi - lo)) & (a[:, 1] < lo + 0.5 * (hi - lo))]
    # crossbar: at some height in the lower half there are >= 3 targets in a row
    rows = np.round(mid[:, 1] / 0.2)
    assert np.bincount((rows - rows.min()).astype(int)).max() >= 3

    L = make_shape("text:L", 10, 0.6).targets
    corner = np.array([L[:, 0].min(), L[:, 1].min()])
    assert np.linalg.norm(L - corner, axis=1).min() < 0.2        # a target in the corner
    assert (np.abs(L[:, 1] - L[:, 1].min()) < 0.1).sum() >= 3     # the foot
    assert (np.abs(L[:, 0] - L[:, 0].min()) < 0.1).sum() >= 5     # the stem

    R = make_shape("text:R", 10, 0.6).targets
    lo, hi = R[:, 1].min(), R[:, 1].max()
    low = R[R[:, 1] < lo + 0.3 * (hi - lo)]
    # an R has a leg: at the bottom there are targets at the stem AND far right of it (a P has not)
    assert np.ptp(low[:, 0]) > 0.5 * np.ptp(R[:, 0])


@pytest.mark.parametrize("text,n", [("RAL", 24), ("RAL", 60), ("RAL", 350), ("Hi!", 40), ("ij", 30), ("R", 777)])
def test_text_connected(text: str, n: int) -> None:
    shape = make_shape(f"text:{text}", n, 0.6)
    assert_valid(shape, n, 0.6)
    assert shape.outline


def test_text_too_small_names_smallest_n() -> None:
    with pytest.raises(InputError, match=r"text:RAL needs at least n = 24"):
        make_shape("text:RAL", 23, 0.6)
    with pytest.raises(InputError, match=r"n = 10"):
        make_shape("text:R", 9, 0.6)
    assert_valid(make_shape("text:RAL", 24, 0.6), 24, 0.6)


def test_text_errors() -> None:
    with pytest.raises(InputError, match="text"):
        make_shape("text:", 10)
    with pytest.raises(InputError, match="text"):
        make_shape("text:   ", 10)
    with pytest.raises(InputError, match="not in the DejaVu Sans font"):
        make_shape("text:\u4e2d", 40)


# ---- files ---------------------------------------------------------------------------------------


def _house_png(path, size=(120, 120), fmt=None):
    im = Image.new("RGB", size, "white")
    d = ImageDraw.Draw(im)
    d.rectangle([20, 40, 100, 110], fill="black")
    d.polygon([(10, 45), (60, 5), (110, 45)], fill=(30, 30, 30))
    d.rectangle([45, 60, 75, 85], fill="white")    # hole
    im.save(path, format=fmt)
    return path


@pytest.mark.parametrize("suffix", [".png", ".jpg"])
def test_image_mask(tmp_path, suffix) -> None:
    path = _house_png(tmp_path / f"house{suffix}")
    shape = make_shape(str(path), 150, 0.5)
    assert_valid(shape, 150, 0.5)
    assert_inside(shape)
    assert len(shape.outline) >= 2       # outer boundary and the hole


def test_image_with_alpha_transparent_is_outside(tmp_path) -> None:
    im = Image.new("RGBA", (60, 60), (0, 0, 0, 0))
    ImageDraw.Draw(im).ellipse([10, 10, 50, 50], fill=(0, 0, 0, 255))
    im.save(tmp_path / "disc.png")
    shape = make_shape(str(tmp_path / "disc.png"), 60)
    assert_valid(shape, 60, 1.0)
    r = np.ptp(np.vstack(shape.outline), axis=0)
    assert abs(r[0] - r[1]) < 0.1 * r[0]     # a disc, not the whole square


def testwrite_svg(tmp_path) -> None:
    svg = tmp_path / "s.svg"
    svg.write_text(
        '<svg xmlns="http://www.w3.org/2000/svg" width="100" height="100">'
        '<g transform="translate(10,10) scale(2)"><path d="M0,0 H30 V30 H0 Z M10,10 v10 h10 v-10 z"/></g>'
        '<circle cx="85" cy="25" r="14"/><path d="M 0 0 L 5 5"/></svg>'
    )
    shape = make_shape(str(svg), 120, 1.0)
    assert_valid(shape, 120, 1.0)
    assert_inside(shape)
    # the square (scaled 2x: 60 wide) keeps its hole (20 wide), the circle is a second part, the open path
    # adds nothing
    parts = sorted(getattr(region_of(shape), "geoms", [region_of(shape)]), key=lambda p: -p.area)
    assert len(parts) == 2
    square, circle = parts
    assert len(square.interiors) == 1 and len(circle.interiors) == 0
    assert square.area / circle.area == pytest.approx((60 ** 2 - 20 ** 2) / (math.pi * 14 ** 2), rel=0.01)
    hole = Polygon(square.interiors[0])
    assert hole.area / square.area == pytest.approx(20 ** 2 / (60 ** 2 - 20 ** 2), rel=1e-6)
    assert not shapely.contains_xy(hole, shape.targets[:, 0], shape.targets[:, 1]).any()


def test_svg_arcs_and_curves(tmp_path) -> None:
    svg = tmp_path / "c.svg"
    svg.write_text('<svg xmlns="http://www.w3.org/2000/svg"><path d="M 0 50 A 50 50 0 1 1 100 50 '
                   'A 50 50 0 1 1 0 50 Z"/></svg>')
    shape = make_shape(str(svg), 200, 1.0)
    assert_valid(shape, 200, 1.0)
    ring = shape.outline[0][:-1]
    radii = np.linalg.norm(ring - ring.mean(axis=0), axis=1)
    assert radii.std() < 0.02 * radii.mean()     # the two arcs make a circle


def test_json_polygon_with_hole(tmp_path) -> None:
    path = tmp_path / "p.json"
    path.write_text(json.dumps({"polygon": [[0, 0], [6, 0], [6, 6], [0, 6]], "holes": [[[2, 2], [4, 2], [4, 4], [2, 4]]]}))
    shape = make_shape(str(path), 100, 1.0)
    assert_valid(shape, 100, 1.0)
    assert_inside(shape)
    assert len(shape.outline) == 2
    hole = Polygon(shape.outline[1])
    assert not shapely.contains_xy(hole, shape.targets[:, 0], shape.targets[:, 1]).any()


def test_csv_used_as_given(tmp_path) -> None:
    pts = np.array([[10.0, 5.0], [11.0, 5.0], [12.0, 5.5], [12.0, 6.5]])
    path = tmp_path / "p.csv"
    path.write_text("x,y\n" + "".join(f"{x},{y}\n" for x, y in pts))
    shape = make_shape(str(path), 4, 1.0)
    assert np.array_equal(shape.targets, pts)   # not scaled, not centred
    assert shape.outline == ()


@pytest.mark.parametrize("name,n", [("example_mask.png", 120), ("example.svg", 120), ("example_polygon.json", 120),
                                    ("example_points.csv", 15)])
def test_shipped_examples_by_bare_name(tmp_path, monkeypatch, name, n) -> None:
    assert (data_dir("shapes") / name).stat().st_size < 50_000
    monkeypatch.chdir(tmp_path)
    shape = make_shape(name, n, 1.0)
    assert_valid(shape, n, 1.0, centred=not name.endswith(".csv"))
    if not name.endswith(".csv"):
        assert_inside(shape)


def test_path_from_cwd_wins_over_shipped(tmp_path, monkeypatch) -> None:
    monkeypatch.chdir(tmp_path)
    (tmp_path / "example.svg").write_text('<svg xmlns="http://www.w3.org/2000/svg"><rect width="40" height="10"/></svg>')
    shape = make_shape("example.svg", 40, 1.0)
    assert len(shape.outline) == 1
    w, h = np.ptp(shape.outline[0], axis=0)
    assert w > 3 * h


# ---- errors --------------------------------------------------------------------------------------


def test_unknown_shape_lists_names_and_forms() -> None:
    with pytest.raises(InputError) as err:
        make_shape("pentagon", 10)
    msg = str(err.value)
    assert "pentagon" in msg
    for name in BUILTIN_SHAPES:
        assert name in msg
    assert "text:" in msg and ".png" in msg and ".csv" in msg


@pytest.mark.parametrize("n", [0, -3, 2.5, "ten", True])
def test_bad_n(n) -> None:
    with pytest.raises(InputError, match="n"):
        make_shape("star", n)


@pytest.mark.parametrize("spacing", [0, -1.0, float("nan"), float("inf"), "wide", "1.0", True, 1e-300, 5e-324,
                                     1.7e308])
def test_bad_spacing(spacing) -> None:
    with pytest.raises(InputError, match="spacing"):
        make_shape("star", 10, spacing)


def test_unreadable_image(tmp_path) -> None:
    (tmp_path / "x.png").write_bytes(b"definitely not a png")
    with pytest.raises(InputError, match="cannot read image"):
        make_shape(str(tmp_path / "x.png"), 10)


def test_image_without_dark_pixels(tmp_path) -> None:
    Image.new("L", (30, 30), 255).save(tmp_path / "white.png")
    with pytest.raises(InputError, match="no dark pixels"):
        make_shape(str(tmp_path / "white.png"), 10)


def test_image_in_separate_parts(tmp_path) -> None:
    im = Image.new("L", (200, 60), 255)
    d = ImageDraw.Draw(im)
    d.rectangle([5, 5, 55, 55], fill=0)
    d.rectangle([145, 5, 195, 55], fill=0)
    im.save(tmp_path / "two.png")
    with pytest.raises(InputError, match="falls apart"):
        make_shape(str(tmp_path / "two.png"), 100)


def test_missing_file(tmp_path) -> None:
    with pytest.raises(InputError, match="not found"):
        make_shape(str(tmp_path / "nope.svg"), 10)


def test_svg_without_closed_path(tmp_path) -> None:
    (tmp_path / "open.svg").write_text('<svg xmlns="http://www.w3.org/2000/svg"><path d="M 0 0 L 10 10 L 20 0"/>'
                                       '<polyline points="0,0 4,4 8,0"/></svg>')
    with pytest.raises(InputError, match="no closed path"):
        make_shape(str(tmp_path / "open.svg"), 10)


def test_svg_not_xml(tmp_path) -> None:
    (tmp_path / "bad.svg").write_text("<svg")
    with pytest.raises(InputError, match="SVG"):
        make_shape(str(tmp_path / "bad.svg"), 10)


@pytest.mark.parametrize("content,match", [
    ("[1, 2]", "polygon"),
    ('{"polygon": [[0, 0], [1, 1]]}', "at least 3"),
    ('{"polygon": [[0, 0], [2, 0], [0, 2], [2, 2]]}', "not valid"),
    ('{"polygon": [[0, 0], [2, 0], [2, 2]], "hole": []}', "unknown key"),
    ('{"polygon": [[0, 0], [2, 0], [2, 2]], "holes": [[[5, 5], [6, 5], [6, 6]]]}', "not valid"),
    ("{not json", "not valid JSON"),
])
def test_bad_json(tmp_path, content, match) -> None:
    (tmp_path / "p.json").write_text(content)
    with pytest.raises(InputError, match=match):
        make_shape(str(tmp_path / "p.json"), 10)


@pytest.mark.parametrize("content,n,match", [
    ("a,b\n0,0\n", 1, "header 'x,y'"),
    ("", 1, "header 'x,y'"),
    ("x,y\n0,0\nnan,1\n", 2, "finite"),
    ("x,y\n0,0\n1,oops\n", 2, "two numbers"),
    ("x,y\n0,0\n1,0\n2,0\n", 5, r"3 points but n = 5"),
    ("x,y\n0,0\n0.5,0\n", 2, "closer than spacing"),
    ("x,y\n0,0\n5,0\n", 2, "not connected"),
])
def test_bad_csv(tmp_path, content, n, match) -> None:
    (tmp_path / "p.csv").write_text(content)
    with pytest.raises(InputError, match=match):
        make_shape(str(tmp_path / "p.csv"), n, 1.0)


def test_unknown_file_kind() -> None:
    with pytest.raises(InputError, match="unknown shape"):
        make_shape("shape.bmp", 10)


# ---- SVG through svgelements: <use>, rounded rects, viewBox and units, transforms ----------------

def _parts(shape: Shape):
    region = region_of(shape)
    return sorted(getattr(region, "geoms", [region]), key=lambda p: p.bounds[0])


def _aspect(shape: Shape) -> float:
    x0, y0, x1, y1 = region_of(shape).bounds
    return (x1 - x0) / (y1 - y0)


def test_svg_use_places_copies_of_a_definition(tmp_path) -> None:
    src = write_svg(tmp_path, '<defs><path id="sq" d="M0 0 h40 v40 h-40 z"/></defs>'
                         '<use href="#sq"/><use xlink:href="#sq" x="41"/><use href="#sq" transform="translate(0 41)"/>')
    shape = make_shape(src, 150, 1.0)
    assert_valid(shape, 150, 1.0)
    assert_inside(shape)
    # three squares of one size in an L: the defs copy itself is not drawn
    region = region_of(shape)
    x0, y0, x1, y1 = region.bounds
    assert (x1 - x0) == pytest.approx(y1 - y0, rel=1e-9)
    assert region.area / ((x1 - x0) ** 2) == pytest.approx(3 * 40 ** 2 / 81 ** 2, rel=1e-6)


def test_svg_symbol_is_drawn_only_where_used(tmp_path) -> None:
    src = write_svg(tmp_path, '<symbol id="s"><rect width="10" height="10"/></symbol><rect x="100" width="30" height="10"/>')
    assert _aspect(make_shape(src, 60, 1.0)) == pytest.approx(3.0, rel=1e-9)       # the symbol is not drawn
    src = write_svg(tmp_path, '<symbol id="s"><rect width="10" height="10"/></symbol><rect x="100" width="30" height="10"/>'
                         '<use href="#s" x="130"/>', name="used.svg")
    assert _aspect(make_shape(src, 60, 1.0)) == pytest.approx(4.0, rel=1e-9)


def test_svg_use_cycles_and_missing_targets(tmp_path) -> None:
    src = write_svg(tmp_path, '<g id="a"><rect width="5" height="5"/><use href="#a"/></g>')
    with pytest.raises(InputError, match=r"s\.svg: a <use> refers to #a, which contains that <use>"):
        make_shape(src, 10)
    src = write_svg(tmp_path, '<rect width="5" height="5"/><use href="#nowhere"/>', name="dangling.svg")
    assert_valid(make_shape(src, 10), 10, 1.0)          # a reference to nothing draws nothing


@pytest.mark.parametrize("rx,ry", [(10, None), (20, 10), (45, None)])
def test_svg_rounded_rect(tmp_path, rx, ry) -> None:
    w, h = 100, 60
    attrs = f'rx="{rx}"' + (f' ry="{ry}"' if ry is not None else "")
    shape = make_shape(write_svg(tmp_path, f'<rect width="{w}" height="{h}" {attrs}/>'), 200, 1.0)
    assert_valid(shape, 200, 1.0)
    assert_inside(shape)
    # SVG clamps rx to w/2 and ry to h/2; ry defaults to rx. Each quarter-ellipse corner is flattened
    # into 8 chords (one per 1/32 turn), whose sector has area 4 sin(pi/16) rx ry instead of pi/4 rx ry
    rx_, ry_ = min(rx, w / 2), min(ry if ry is not None else rx, h / 2)
    region = region_of(shape)
    x0, y0, x1, y1 = region.bounds
    expected = (w * h - 4 * rx_ * ry_ * (1 - 4 * math.sin(math.pi / 16))) / (w * h)
    assert region.area / ((x1 - x0) * (y1 - y0)) == pytest.approx(expected, rel=1e-6)
    # a target in a corner of the bounding box would be outside the rounding
    corner = np.array([[x0, y0], [x1, y0], [x0, y1], [x1, y1]])
    assert cKDTree(shape.targets).query(corner)[0].min() > 0.25 * rx_ * (x1 - x0) / w


def test_svg_viewbox_stretches_without_preserving_aspect(tmp_path) -> None:
    body = '<rect width="20" height="10"/>'
    assert _aspect(make_shape(write_svg(tmp_path, body, 'width="200" height="100" viewBox="0 0 20 10"'), 80)) == \
        pytest.approx(2.0, rel=1e-9)
    stretched = write_svg(tmp_path, body, 'width="200" height="50" viewBox="0 0 20 10" preserveAspectRatio="none"', "st.svg")
    assert _aspect(make_shape(stretched, 80)) == pytest.approx(4.0, rel=1e-9)
    nested = write_svg(tmp_path, '<rect width="10" height="10"/><svg x="10" width="30" height="10" viewBox="0 0 1 1" '
                            'preserveAspectRatio="none"><rect width="1" height="1"/></svg>', name="nested.svg")
    assert _aspect(make_shape(nested, 80)) == pytest.approx(4.0, rel=1e-9)


def test_svg_units_are_converted(tmp_path) -> None:
    # 1 in = 25.4 mm = 96 px: three rows of equal width, each 20 px high
    src = write_svg(tmp_path, '<rect width="1in" height="20"/><rect y="20" width="25.4mm" height="20"/>'
                         '<rect y="40" width="96" height="20"/>')
    shape = make_shape(src, 100, 1.0)
    assert _aspect(shape) == pytest.approx(96 / 60, rel=1e-6)
    assert region_of(shape).area / np.prod(np.ptp(np.vstack(shape.outline), axis=0)) == pytest.approx(1.0, rel=1e-6)


def test_svg_transforms_compose(tmp_path) -> None:
    # rotate(90) about the rect's centre turns a 40 x 10 bar upright; the group's scale(2, 1) then widens it
    src = write_svg(tmp_path, '<g transform="scale(2 1)"><rect x="0" y="0" width="40" height="10" '
                         'transform="rotate(90 20 5)"/></g>')
    assert _aspect(make_shape(src, 60)) == pytest.approx(2 * 10 / 40, rel=1e-9)
    skew = write_svg(tmp_path, '<rect width="10" height="10" transform="skewX(45)"/>', name="skew.svg")
    shape = make_shape(skew, 60)
    assert _aspect(shape) == pytest.approx(2.0, rel=1e-9)            # a parallelogram twice as wide as high
    assert region_of(shape).area / np.prod(np.ptp(np.vstack(shape.outline), axis=0)) == pytest.approx(0.5, rel=1e-9)


def test_svg_hidden_and_open_elements_draw_nothing(tmp_path) -> None:
    src = write_svg(tmp_path, '<rect width="30" height="10"/><rect x="40" width="10" height="10" display="none"/>'
                         '<polyline points="30,0 60,0 60,10"/><line x1="0" y1="0" x2="90" y2="0"/>')
    assert _aspect(make_shape(src, 60)) == pytest.approx(3.0, rel=1e-9)
