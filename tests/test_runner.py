import csv
import json
import subprocess
import sys
import tomllib
from dataclasses import replace

import numpy as np
import pytest
from scipy.spatial import cKDTree

from swarm_bullet.data import data_dir
from swarm_bullet.runner import run_scenario
from swarm_bullet.scenario import Stage, load_scenario, parse_scenario

SMALL = """
name = "t"
seed = 3
[swarm]
n = 16
[[stages]]
shape = "star"
timeout = 60
"""


def _cli(*args, cwd):
    return subprocess.run([sys.executable, "-m", "swarm_bullet", *args], cwd=cwd, capture_output=True, text=True,
                          timeout=300)


def test_run_writes_every_output(tmp_path):
    (tmp_path / "s.toml").write_text(SMALL)
    res = _cli("run", "s.toml", "--out", "out", cwd=tmp_path)
    assert res.returncode == 0, res.stderr
    out = tmp_path / "out"
    for name in ("summary.json", "timeseries.csv", "trajectory.npz", "trajectories.png", "convergence.png"):
        assert (out / name).stat().st_size > 0, name
    summary = json.loads((out / "summary.json").read_text())
    for key in ("name", "seed", "world", "controller", "n", "converged", "sim_time_s", "wall_time_s", "stages"):
        assert key in summary
    stage = summary["stages"][0]
    for key in ("shape", "converged", "convergence_time_s", "final_m1", "min_pair_distance_m", "robot_contacts",
                "lower_bound_s"):
        assert key in stage
    assert summary["converged"] and stage["robot_contacts"] is None
    assert stage["min_pair_distance_m"] > 2 * 0.15
    assert stage["convergence_time_s"] >= stage["lower_bound_s"]
    rows = list(csv.DictReader(open(out / "timeseries.csv")))
    assert float(rows[-1]["m1"]) > 0.99 and float(rows[0]["m1"]) == pytest.approx(0.0, abs=1e-9)
    traj = np.load(out / "trajectory.npz")
    assert traj["positions"].shape[1:] == (16, 2) and len(traj["t"]) == len(rows)
    assert traj["failed_0"].shape == (16,) and not traj["failed_0"].any()


def test_robots_on_target_counts_within_the_stage_tolerance():
    loose = SMALL.replace("timeout = 60", "timeout = 60\ntolerance = 0.3")
    _, rec = run_scenario(parse_scenario(tomllib.loads(loose), "t.toml"), progress=False)
    tree = cKDTree(rec.targets[0])
    for row, positions in zip(rec.rows, rec.positions):
        assert row["on_target"] == int((tree.query(positions)[0] <= 0.3).sum())
    assert rec.rows[-1]["on_target"] == 16


def test_the_recording_names_the_robots_failed_in_each_stage():
    text = SMALL + '[[stages]]\nshape = "ring"\ntimeout = 20\n[faults]\nrobot_failures = [{t = 1.0, count = 3}]\n'
    _, rec = run_scenario(parse_scenario(tomllib.loads(text), "f.toml"), progress=False)
    assert [int(f.sum()) for f in rec.failed] == [3, 3]          # failed for good: still failed in stage 2
    last = np.flatnonzero(np.asarray(rec.stages) == 0)
    frozen = rec.positions[last[-1]][rec.failed[0]]
    np.testing.assert_allclose(rec.positions[last[-2]][rec.failed[0]], frozen)   # they stopped where they failed


def test_the_gif_greys_out_robots_from_the_moment_they_fail(tmp_path):
    from PIL import Image, ImageChops

    from swarm_bullet.animation import write_gif

    text = SMALL + '[faults]\nrobot_failures = [{t = 1.0, count = 3}]\n'
    summary, rec = run_scenario(parse_scenario(tomllib.loads(text), "f.toml"), progress=False)
    assert np.isfinite(rec.failed_at).sum() == 3
    np.testing.assert_allclose(rec.failed_at[np.isfinite(rec.failed_at)], 1.0)
    np.testing.assert_array_equal(np.isfinite(rec.failed_at), rec.failed[0])
    times = np.asarray(rec.times)
    before, after = int(np.flatnonzero(times < 1.0 - 1e-6)[-1]), int(np.flatnonzero(times >= 1.0 - 1e-6)[0])
    keep = slice(before - 1, after + 2)                             # the frames around the failure only
    for name in ("times", "stages", "positions", "headings", "rows"):
        setattr(rec, name, getattr(rec, name)[keep])
    before, after = before - keep.start, after - keep.start
    write_gif(rec, summary, tmp_path / "marked.gif", r_body=0.15, progress=False, size_px=240)
    rec.failed_at = None                                            # the same frames, no robot marked
    write_gif(rec, summary, tmp_path / "plain.gif", r_body=0.15, progress=False, size_px=240)

    def frame(path, k):
        with Image.open(path) as im:
            im.seek(k)
            return im.convert("RGB")

    def differ(k):
        return ImageChops.difference(frame(tmp_path / "marked.gif", k), frame(tmp_path / "plain.gif", k)).getbbox()

    assert differ(before) is None and differ(after) is not None


def test_same_seed_same_summary():
    sc = parse_scenario(__import__("tomllib").loads(SMALL), "t.toml")
    a, _ = run_scenario(sc, progress=False)
    b, _ = run_scenario(sc, progress=False)
    a.pop("wall_time_s"), b.pop("wall_time_s")
    assert a == b
    c, _ = run_scenario(replace(sc, seed=4), progress=False)
    assert c["stages"][0]["lower_bound_s"] != a["stages"][0]["lower_bound_s"]


def test_stages_run_in_sequence_from_where_the_last_left_off():
    sc = parse_scenario(__import__("tomllib").loads(SMALL), "t.toml")
    sc = replace(sc, n=10, stages=(Stage("text:R", 0.6, 60.0), Stage("text:L", 0.6, 60.0)))
    summary, rec = run_scenario(sc, progress=False)
    assert [s["shape"] for s in summary["stages"]] == ["text:R", "text:L"]
    assert all(s["converged"] for s in summary["stages"])
    first_frame_stage2 = rec.stages.index(1)
    np.testing.assert_allclose(rec.positions[first_frame_stage2], rec.positions[first_frame_stage2 - 1], atol=1e-6)


def test_every_shipped_kinematic_scenario_runs_small():
    """Each shipped scenario, shrunk to 12 robots and 20 s per stage, runs through the same runner."""
    for path in sorted(data_dir("scenarios").glob("*.toml")):
        if "base" in tomllib.loads(path.read_text()):   # a sweep file
            continue
        sc = load_scenario(path)
        if sc.world != "kinematic":
            continue
        small = replace(sc, n=12, stages=tuple(replace(st, timeout=20.0) for st in sc.stages))
        summary, _ = run_scenario(small, progress=False)
        assert len(summary["stages"]) == len(sc.stages), path.name
        assert all(s["min_pair_distance_m"] > 2 * 0.105 for s in summary["stages"]), path.name


def test_bad_scenario_exits_2_without_output(tmp_path):
    (tmp_path / "bad.toml").write_text(SMALL.replace("timeout = 60", "timeout = -1"))
    res = _cli("run", "bad.toml", "--out", "out", cwd=tmp_path)
    assert res.returncode == 2
    assert "error: bad.toml: stages[0].timeout must be > 0, got -1" in res.stderr
    assert "Traceback" not in res.stderr
    assert not (tmp_path / "out").exists()


def test_unknown_scenario_exits_2(tmp_path):
    res = _cli("run", "nope.toml", "--out", "out", cwd=tmp_path)
    assert res.returncode == 2 and "not found" in res.stderr and "fig5_star" in res.stderr
    scenarios, sweeps = res.stderr.split("shipped scenarios: ")[1].split("; shipped sweeps: ")
    assert "small_star" in scenarios and "fig5c" not in scenarios and "fig5c" in sweeps     # each by its kind


def _sideways_share(rec) -> np.ndarray:
    """Per recorded move longer than 1 mm: the sideways part of the chord, relative to the heading
    halfway through the move, over the chord's length (0 for a robot that drives only along its heading)."""
    pos, head = np.asarray(rec.positions, float), np.asarray(rec.headings, float)
    chord = pos[1:] - pos[:-1]
    mid = head[:-1] + 0.5 * np.angle(np.exp(1j * (head[1:] - head[:-1])))
    sideways = np.abs(-np.sin(mid) * chord[..., 0] + np.cos(mid) * chord[..., 1])
    length = np.linalg.norm(chord, axis=2)
    moved = length > 1e-3
    return sideways[moved] / length[moved]


def test_unicycle_world_runs_through_the_same_runner_and_senses_contacts():
    sc = replace(parse_scenario(tomllib.loads(SMALL), "t.toml"), record_every=0.1)
    kin, kin_rec = run_scenario(sc, progress=False)
    uni, rec = run_scenario(replace(sc, world="unicycle"), progress=False)
    stage = uni["stages"][0]
    assert uni["world"] == "unicycle" and stage["converged"]
    assert stage["robot_contacts"] == 0 and stage["min_pair_distance_m"] > 2 * 0.15
    # the nonholonomic constraint: a unicycle robot only ever drives along its heading (arcs), while
    # the kinematic world's point robots also move sideways
    assert _sideways_share(rec).max() < 1e-3
    assert _sideways_share(kin_rec).max() > 0.1
    assert np.ptp(np.asarray(rec.headings), axis=0).max() > 0.5


def test_gui_needs_a_world_with_a_window():
    from swarm_bullet.errors import InputError
    from swarm_bullet.runner import make_world

    sc = parse_scenario(tomllib.loads(SMALL), "t.toml")
    with pytest.raises(InputError, match="--gui needs a world with a window; the kinematic world has none"):
        make_world(sc, gui=True)


def test_the_gif_has_a_frame_per_recorded_frame_and_shows_progress_when_asked(tmp_path, capsys):
    from PIL import Image

    from swarm_bullet.animation import write_gif

    summary, rec = run_scenario(parse_scenario(tomllib.loads(SMALL), "t.toml"), progress=False)
    write_gif(rec, summary, tmp_path / "quiet.gif", r_body=0.15, progress=False)
    assert capsys.readouterr().err == ""
    write_gif(rec, summary, tmp_path / "run.gif", r_body=0.15, max_frames=5, progress=True)
    assert "run.gif" in capsys.readouterr().err                     # tqdm's bar over the frames
    with Image.open(tmp_path / "quiet.gif") as quiet, Image.open(tmp_path / "run.gif") as short:
        assert quiet.n_frames == len(rec.positions) and 5 <= short.n_frames <= 6   # the last frame kept


def test_gui_runs_keep_native_prints_off_stdout(capfd):
    import os

    from swarm_bullet.cli import native_stdout_to_stderr

    with native_stdout_to_stderr(True):                # what pybullet's render thread prints, from C
        os.write(1, b"ven = vendor\n")
    os.write(1, b"ours\n")
    out, err = capfd.readouterr()
    assert out == "ours\n" and err == "ven = vendor\n"
    with native_stdout_to_stderr(False):
        os.write(1, b"plain\n")
    assert capfd.readouterr().out == "plain\n"
