"""Writing results without leaving half-written files behind, and the checks on output paths.

Every output folder this package writes holds a marker file, `MARKER`. An existing, non-empty
`--out` folder is refused unless `--force` is given; with `--force` it is replaced whole (never a
mix of two runs), and only if it holds the marker: a folder of someone else's files is never
deleted.
"""

from __future__ import annotations

import os
import shutil
import tempfile
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

from .errors import InputError

MARKER = ".swarm-bullet-output"


def check_writable_parent(path: Path) -> None:
    """Raise InputError unless the folder that will hold `path` exists (or can be made) and is writable.

    Tries a real write in the nearest existing folder: permission bits alone say little to root.
    """
    parent = Path(os.path.abspath(path)).parent
    probe = parent
    while not probe.exists():
        probe = probe.parent
    if not probe.is_dir():
        raise InputError(f"--out {parent}: {probe} is a file, not a folder")
    try:
        fd, name = tempfile.mkstemp(prefix=".write-test-", dir=probe)
        os.close(fd)
        os.unlink(name)
    except OSError as exc:
        raise InputError(f"--out {parent}: folder {probe} is not writable ({exc.strerror})") from None


def out_path(text: str) -> Path:
    """A --out argument as a Path; an empty or blank string is refused (Path('') would mean '.')."""
    if not text.strip():
        raise InputError(f"--out must name a file or folder, got {text!r}")
    return Path(text)


def out_argument(text: str) -> Path:
    """`out_path` as an argparse type: a refusal is a usage error of the --out argument."""
    import argparse

    try:
        return out_path(text)
    except InputError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


def check_out_dir(path: Path, force: bool, *, resumable: str | None = None) -> bool:
    """Check an output folder before any work; returns True if it exists and will be replaced (--force).

    A file in the way is refused. An existing folder that is not empty is refused unless `force`,
    and with `force` only if this package wrote it (it holds MARKER). `resumable` names a file
    (trials.csv) whose presence makes a non-empty folder acceptable without `force` (a sweep resumes).
    """
    path = Path(path)
    if path.exists() and not path.is_dir():
        raise InputError(f"--out {path}: is a file, not a folder; give a new or empty folder")
    check_writable_parent(path / "x")
    if not path.is_dir() or not any(path.iterdir()):
        return False
    if resumable is not None and (path / resumable).is_file() and not force:
        return False
    if not force:
        raise InputError(f"--out {path}: folder exists and is not empty; give a new or empty folder, "
                         "or --force to replace its contents")
    if not (path / MARKER).is_file():
        raise InputError(f"--out {path}: holds files swarm-bullet did not write (no {MARKER}); "
                         "not replacing them even with --force: delete them yourself or give another folder")
    return True


def check_out_file(path: Path, force: bool, formats: dict[str, str] | None = None) -> None:
    """Check an output file before any work: not a folder, not overwritten without `force`, and (if
    `formats` is given, suffix -> description) a suffix that names one of `formats`."""
    path = Path(path)
    if path.is_dir():
        raise InputError(f"--out {path}: is a folder; give a file name")
    if formats is not None:
        suffix = path.suffix.lower().lstrip(".")
        if suffix not in formats:
            raise InputError(f"--out {path}: the suffix sets the format; {('.' + suffix) if suffix else 'no suffix'} "
                             f"is not one matplotlib writes (use one of: {', '.join('.' + f for f in sorted(formats))})")
    if path.exists() and not force:
        raise InputError(f"--out {path}: exists; give another name, or --force to overwrite it")
    check_writable_parent(path)


def image_formats() -> dict[str, str]:
    """What `shapes show` can write: matplotlib's formats ('pgf' only where its TeX is installed)."""
    import shutil

    import matplotlib

    matplotlib.use("Agg")
    from matplotlib.backend_bases import FigureCanvasBase

    formats = dict(FigureCanvasBase.get_supported_filetypes())
    if shutil.which(matplotlib.rcParams["pgf.texsystem"]) is None:
        formats.pop("pgf", None)
    return formats


@contextmanager
def atomic_file(path: str | os.PathLike) -> Iterator[Path]:
    """Yield a temporary path beside `path`; rename it onto `path` only if the block succeeds."""
    target = Path(path)
    check_writable_parent(target)
    target.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{target.name}.", suffix=target.suffix, dir=target.parent)
    os.close(fd)
    tmp_path = Path(tmp)
    try:
        yield tmp_path
        os.replace(tmp_path, target)
    finally:
        if tmp_path.exists():
            tmp_path.unlink()


def mark(folder: Path) -> None:
    """Write MARKER into `folder` (this package wrote it: --force may replace it)."""
    (Path(folder) / MARKER).write_text("written by swarm-bullet; --force may replace this folder\n",
                                       encoding="utf-8")


def replace_dir(target: Path, new: Path) -> None:
    """Put folder `new` in the place of `target` (removed whole if it exists); both in one parent."""
    if target.is_dir() and any(target.iterdir()):
        old = Path(tempfile.mkdtemp(prefix=f".{target.name}.old-", dir=target.parent))
        os.replace(target, old / "x")
        os.replace(new, target)
        shutil.rmtree(old, ignore_errors=True)
    else:
        if target.is_dir():
            target.rmdir()
        os.replace(new, target)


@contextmanager
def atomic_dir(path: str | os.PathLike) -> Iterator[Path]:
    """Yield a temporary folder beside `path`; on success it replaces `path` whole (old files go).

    Callers check `path` first (check_out_dir): a non-empty folder is replaced only with --force.
    """
    target = Path(os.path.abspath(path))
    check_writable_parent(target)
    target.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{target.name}.partial-", dir=target.parent))
    try:
        yield tmp
        mark(tmp)
        replace_dir(target, tmp)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
