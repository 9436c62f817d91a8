"""make_shape under hostile input: every file and argument works or raises InputError, fast and small."""

from __future__ import annotations

import math
import re
import time

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from swarm_bullet.errors import InputError
from swarm_bullet.shapes import make_shape

from shape_helpers import SVG_NS, assert_valid, write_svg

# ---- hostile input: every file and argument works or raises InputError, fast and small --------------


def _png_header(path, width: int, height: int):
    """A PNG of a few dozen bytes whose header claims width x height pixels (its data is cut short)."""
    import struct
    import zlib

    def chunk(kind: bytes, data: bytes) -> bytes:
        return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data))

    path.write_bytes(b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", struct.pack(">IIBBBBB", width, height, 8, 0, 0, 0, 0))
                     + chunk(b"IDAT", zlib.compress(b"\x00" * 16)) + chunk(b"IEND", b""))
    return str(path)


def _refused(source, n=50, spacing=1.0, match="", seconds=2.0, megabytes=100) -> str:
    """make_shape refuses with an InputError matching `match`, within `seconds` and `megabytes` allocated."""
    import tracemalloc

    tracemalloc.start()
    t0 = time.perf_counter()
    try:
        with pytest.raises(InputError, match=match) as err:
            make_shape(source, n, spacing)
        elapsed = time.perf_counter() - t0
        peak = tracemalloc.get_traced_memory()[1] / 2 ** 20
    finally:
        tracemalloc.stop()
    assert elapsed < seconds, elapsed
    assert peak < megabytes, peak
    return str(err.value)


@pytest.mark.parametrize("source", ["star", "text:R", "example_points.csv", "example.svg"])
@pytest.mark.parametrize("n", [10 ** 7, 10 ** 9, 1e12])
def test_huge_n_is_refused_before_any_work(source, n) -> None:
    msg = _refused(source, n, match="max_targets")
    assert "SWARM_BULLET_MAX_TARGETS" in msg


def test_budgets_can_be_raised_or_lowered(monkeypatch) -> None:
    monkeypatch.setenv("SWARM_BULLET_MAX_TARGETS", "20")
    _refused("star", 21, match=r"above the limit of 20 \(max_targets\)")
    assert_valid(make_shape("star", 20), 20, 1.0)
    monkeypatch.setenv("SWARM_BULLET_MAX_LATTICE_POINTS", "100")
    _refused("star", 20, match=r"built-in shape 'star' at n = 20 .*max_lattice_points")


@pytest.mark.parametrize("width,height,match", [
    (100_000, 100_000, r"claims100000\.png: its header claims more pixels than Pillow will decode.*max_image_pixels"),
    (20_000, 20_000, r"claims20000\.png: its header claims more pixels.*max_image_pixels"),
    (6_000, 6_000, r"claims6000\.png \(6000 x 6000 pixels\) asks for 36000000 pixels.*max_image_pixels"),
])
def test_image_bomb_refused_from_its_header(tmp_path, width, height, match) -> None:
    path = _png_header(tmp_path / f"claims{width}.png", width, height)
    assert (tmp_path / f"claims{width}.png").stat().st_size < 200
    _refused(path, match=match, megabytes=20)


@pytest.mark.parametrize("content,match", [
    (b"\x89PNG\r\n\x1a\n" + b"\x00" * 40, "cannot read image"),
    (b"GIF89a" + b"\x00" * 40, "cannot read image"),                    # only PNG and JPEG are opened
    (b"%!PS-Adobe-3.0 EPSF-3.0\n%%BoundingBox: 0 0 9 9\n", "cannot read image"),
])
def test_image_not_png_or_jpeg(tmp_path, content, match) -> None:
    (tmp_path / "x.png").write_bytes(content)
    _refused(str(tmp_path / "x.png"), match=match)


def test_svg_with_too_many_segments_is_refused_before_parsing(tmp_path, monkeypatch) -> None:
    import svgelements

    def never(*args, **kwargs):
        raise AssertionError("svgelements (and GEOS after it) must not see a file over budget")

    monkeypatch.setattr(svgelements.SVG, "parse", never)
    segments = " ".join(f"L{i % 997} {i // 997}" for i in range(250_000))
    src = write_svg(tmp_path, f'<path d="M0 0 {segments} Z"/>')
    _refused(src, match=r"s\.svg: path segments asks for 250001 path segments .*max_svg_segments", seconds=3)
    # the same family at a small size, under a lowered budget
    monkeypatch.setenv("SWARM_BULLET_MAX_SVG_SEGMENTS", "100")
    _refused(write_svg(tmp_path, '<polygon points="' + " ".join(f"{i},{i % 2}" for i in range(101)) + '"/>', name="p.svg"),
             match="max_svg_segments")


def test_svg_use_expansion_is_budgeted(tmp_path) -> None:
    # each level doubles the one before: 2^30 rects once every <use> is expanded
    defs = '<rect id="u0" width="5" height="5"/>' + "".join(
        f'<g id="u{i}"><use href="#u{i - 1}"/><use xlink:href="#u{i - 1}"/></g>' for i in range(1, 31))
    _refused(write_svg(tmp_path, f"<defs>{defs}</defs><use href='#u30'/>"),
             match=r"with each <use> expanded\): elements .*max_svg_elements")


@pytest.mark.parametrize("kind", ["svg", "json"])
def test_deep_nesting_is_refused_without_recursion(tmp_path, kind) -> None:
    if kind == "svg":
        src = write_svg(tmp_path, "<g>" * 5000 + '<rect width="5" height="5"/>' + "</g>" * 5000)
    else:
        (tmp_path / "deep.json").write_text('{"polygon": ' + "[" * 5000 + "]" * 5000 + "}")
        src = str(tmp_path / "deep.json")
    _refused(src, match=r"nesting asks for \d+ levels of nesting .*max_nesting")


def test_svg_entities_are_refused(tmp_path) -> None:
    laughs = "".join(f'<!ENTITY a{i} "{("&a%d;" % (i - 1)) * 10 if i else "ha"}">' for i in range(9))
    (tmp_path / "e.svg").write_text(f'<?xml version="1.0"?><!DOCTYPE svg [{laughs}]>'
                                    f'<svg {SVG_NS}><desc>&a8;</desc><rect width="5" height="5"/></svg>')
    _refused(str(tmp_path / "e.svg"), match="e.svg: declares XML entities")


@pytest.mark.parametrize("body,match", [
    ('<path id="p1" d="M 0 0 L 10 x 10 0 Z"/>', r"<path id=\"p1\"> \(element 2\) has d='M 0 0 L 10 x 10 0 Z', which is not valid"),
    ('<rect transform="rotate(x)" width="5" height="5"/>', r"<rect> \(element 2\) has transform='rotate\(x\)'"),
    ('<path d="M 0 0 L 1e999 0 L 0 10 Z"/>', r"<path> \(closed shape 1\) has a coordinate that is not a finite number"),
    ('<path d="M 0 0 L 1e300 0 L 0 1e300 Z"/>', "enclose no area of finite size"),
    ('<rect width="0" height="5"/><circle r="0"/><path d="M0 0 L0 0 L0 0 Z"/>', "no closed path"),
    ('<rect transform="scale(0)" width="5" height="5"/>', "no closed path"),
    ('<polyline points="0,0 5,5 10,0"/>', "no closed path"),
])
def test_bad_or_degeneratewrite_svg(tmp_path, body, match) -> None:
    _refused(write_svg(tmp_path, body), match=r"SVG s\.svg.*" + match)


@pytest.mark.parametrize("suffix,content,match", [
    (".svg", b'<svg xmlns="http://www.w3.org/2000/svg">\x00<rect width="5" height="5"/></svg>', "not well-formed XML"),
    (".svg", b'<svg xmlns="http://www.w3.org/2000/svg"><desc>\xe9\xff</desc></svg>', "not well-formed XML"),
    (".svg", b"", "not well-formed XML"),
    (".json", b'{"polygon": [[0,0],[1,0],[0,1]]}\x00', "contains a NUL byte at byte 32"),
    (".json", b'{"polygon": [[0,0],[1,0],[0,1]], "\xe9": 1}', "is not UTF-8 text"),
    (".json", b"", "not valid JSON"),
    (".csv", b"x,y\n0,0\x00\n1,0\n", "contains a NUL byte at byte 7"),
    (".csv", b"x,y\n0,0\n1,\xe9\n", "is not UTF-8 text"),
    (".csv", b'x,y\n"0,0\n1,0\n', "row 2: expected 2 values"),
])
def test_malformed_nul_and_non_utf8_files(tmp_path, suffix, content, match) -> None:
    path = tmp_path / f"bad{suffix}"
    path.write_bytes(content)
    msg = _refused(str(path), n=2, match=match)
    assert "bad" + suffix in msg


@pytest.mark.parametrize("text,code", [
    ("A\u200bB", "U+200B"), ("A\u202eB", "U+202E"), ("\ufeffA", "U+FEFF"), ("A\u00adB", "U+00AD"),
    ("A\x00", "U+0000"), ("A\x1b", "U+001B"), ("\ue000", "U+E000"), ("A\ud800", "U+D800"), ("\u0600A", "U+0600"),
])
def test_text_with_invisible_characters(text, code) -> None:
    msg = _refused(f"text:{text}", 40, 0.6, match=r"text: character \d, " + re.escape(code))
    assert "draws nothing" in msg


def test_text_too_long() -> None:
    _refused("text:" + "A" * 10_000, 40, match=r"asks for 10000 characters .*max_text_length")


@pytest.mark.parametrize("content,match", [
    ('{"polygon": [[0, 0], [1, 1], [2, 2]]}', "not valid"),                  # collinear
    ('{"polygon": [[0, 0], [0, 0], [0, 0]]}', "not valid"),                  # one point
    ('{"polygon": [[0, 0], [true, 0], [0, 1]]}', r"polygon\[1\] must be an \[x, y\] pair of numbers"),
    ('{"polygon": [[0, 0], [NaN, 0], [0, 1]]}', r"polygon\[1\] has a non-finite coordinate"),
    ('{"polygon": [[0, 0], [1' + "0" * 400 + ', 0], [0, 1]]}', "too large for a float"),
    ('{"polygon": [[0, 0], [1, 0], [0, 1]], "holse": []}', "unknown key 'holse'; did you mean 'holes'"),
    ('{"polygon": [[0, 0], [1e300, 0], [0, 1e300]]}', "no area"),
])
def test_degenerate_json(tmp_path, content, match) -> None:
    (tmp_path / "p.json").write_text(content)
    _refused(str(tmp_path / "p.json"), match="p.json: .*" + match)


def test_json_vertex_budget(tmp_path, monkeypatch) -> None:
    monkeypatch.setenv("SWARM_BULLET_MAX_POLYGON_VERTICES", "100")
    ring = ", ".join(f"[{math.cos(t):.6f}, {math.sin(t):.6f}]" for t in np.linspace(0, 6.2, 150))
    (tmp_path / "p.json").write_text('{"polygon": [' + ring + "]}")
    _refused(str(tmp_path / "p.json"), match="max_polygon_vertices")


@pytest.mark.parametrize("rows,n,match", [
    (["0,0", "0,0"], 2, r"rows 2 and 3 are the same point \(0, 0\)"),
    (["0,0", "1,0", "-0,0"], 3, r"rows 2 and 4 are the same point"),
    (["0,0", "1,0", "2,0"], 4, r"has 3 points but n = 4"),
    (["0,0", "inf,0"], 2, "finite"),
    (["0,0", "1,0x"], 2, "two numbers"),
])
def test_bad_csv_points(tmp_path, rows, n, match) -> None:
    (tmp_path / "p.csv").write_text("x,y\n" + "\n".join(rows) + "\n")
    _refused(str(tmp_path / "p.csv"), n=n, match="p.csv.*" + match)


def test_csv_row_budget_and_many_duplicates(tmp_path, monkeypatch) -> None:
    (tmp_path / "dups.csv").write_text("x,y\n" + "0,0\n" * 20_000)
    _refused(str(tmp_path / "dups.csv"), n=20_000, match="rows 2 and 3 are the same point")
    monkeypatch.setenv("SWARM_BULLET_MAX_CSV_ROWS", "100")
    (tmp_path / "rows.csv").write_text("x,y\n" + "".join(f"{i},0\n" for i in range(150)))
    _refused(str(tmp_path / "rows.csv"), n=150, match=r"rows.csv: rows asks for 150 rows .*max_csv_rows")


def test_region_in_many_separate_parts_is_refused_quickly(tmp_path) -> None:
    specks = "".join(f'<path d="M{2 * i} 0 l0.5 0 l0 0.5 z"/>' for i in range(400))
    _refused(write_svg(tmp_path, specks), match="falls apart at n = 50", seconds=4)


@pytest.mark.parametrize("source,match", [
    ("x" * 100_000 + ".svg", r"cannot be opened|not found"),
    ("a\x00b.svg", "unknown shape"),
    ("", "unknown shape"),
])
def test_odd_source_strings(source, match) -> None:
    msg = _refused(source, match=match)
    assert len(msg) < 2000          # a long source is cut short in the message


def test_a_directory_is_not_a_shape_file(tmp_path) -> None:
    (tmp_path / "d.svg").mkdir()
    _refused(str(tmp_path / "d.svg"), match="not a regular file")


FUZZ_FORMS = {".svg": (b"<svg", b"<path d='M0 0 L5 0 L0 5 Z'/>", b"<use href='#a'/>", b"</svg>"),
              ".json": (b'{"polygon": ', b"[[0, 0], [3, 0], [0, 3]]", b"[", b"}"),
              ".csv": (b"x,y\n", b"0,0\n", b"1,0\n", b"\xff")}


@settings(max_examples=40, deadline=None)
@given(suffix=st.sampled_from(sorted(FUZZ_FORMS)), data=st.data())
def test_fuzzed_shape_files_work_or_raise_input_error(tmp_path_factory, suffix, data) -> None:
    pieces = st.sampled_from(FUZZ_FORMS[suffix]) | st.binary(max_size=12)
    content = b"".join(data.draw(st.lists(pieces, max_size=8)))
    path = tmp_path_factory.mktemp("fuzz") / f"f{suffix}"
    path.write_bytes(content)
    t0 = time.perf_counter()
    try:
        shape = make_shape(str(path), 3, 1.0)
    except InputError as exc:
        assert path.name in str(exc)
    else:
        assert shape.targets.shape == (3, 2)
    assert time.perf_counter() - t0 < 2.0
