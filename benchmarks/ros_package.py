"""An empty ROS-style package for the benchmarks' own robot descriptions (never a copy of ROBOTIS's)."""

from __future__ import annotations

from pathlib import Path


def make_package(folder: Path, name: str) -> Path:
    """folder/src/NAME with urdf/, meshes/ and a package.xml naming it (what package://NAME/ finds)."""
    pkg = folder / "src" / name
    (pkg / "urdf").mkdir(parents=True)
    (pkg / "meshes").mkdir()
    (pkg / "package.xml").write_text(f"<package format='3'><name>{name}</name></package>\n")
    return pkg
