"""Robot profiles and the scenario's robot table (swarm_bullet.robots)."""

import math

import pytest
from test_robot_description import RADIUS, SEPARATION, body_circumradius, write_package

from swarm_bullet.errors import InputError
from swarm_bullet.robot_description import load_description
from swarm_bullet.robots import (
    DEFAULT_V_MAX,
    AVOID_BEYOND_BODY,
    ROBOT_PROFILES,
    avoidance_range,
    check_spacing,
    parse_robot,
)


@pytest.fixture(autouse=True)
def _own_cache(tmp_path, monkeypatch):
    monkeypatch.setenv("SWARM_BULLET_CACHE", str(tmp_path / "cache"))


@pytest.mark.parametrize("name", sorted(ROBOT_PROFILES))
def test_built_in_profiles_match_their_files(name):
    prof = ROBOT_PROFILES[name]
    desc = load_description(prof.urdf_path(), verbose=False)
    assert desc.wheel_joints == prof.wheel_joints
    assert desc.wheel_radius == pytest.approx(prof.wheel_radius, rel=1e-4)
    assert desc.wheel_separation == pytest.approx(prof.wheel_separation, rel=1e-4)
    assert desc.r_body == pytest.approx(prof.r_body, rel=1e-4)
    assert desc.mass == pytest.approx(prof.mass, rel=0.02)
    assert desc.no_inertial == () and desc.contact_height == pytest.approx(0.0, abs=1e-9)


def test_turtlebot3_footprints_are_robotis_box_corners():
    # Burger: 0.140 m box centred 0.032 m behind the axle; Waffle Pi: 0.266 m box, 0.064 m behind
    assert ROBOT_PROFILES["turtlebot3-burger"].r_body == pytest.approx(math.hypot(0.032 + 0.07, 0.07), abs=1e-4)
    assert ROBOT_PROFILES["turtlebot3-waffle-pi"].r_body == pytest.approx(math.hypot(0.064 + 0.133, 0.133), abs=1e-4)


def _scenario_dir(tmp_path):
    urdf = write_package(tmp_path / "ws")
    folder = tmp_path / "scenarios"
    folder.mkdir()
    return folder, urdf


def test_table_paths_are_relative_to_the_scenario_file(tmp_path):
    folder, urdf = _scenario_dir(tmp_path)
    rel = "../ws/src/demo_description/urdf/robot.urdf.xacro"
    prof = parse_robot({"urdf": rel, "xacro_args": {"namespace": "r1_"}}, str(folder / "run.toml"))
    assert prof.urdf == str(urdf.resolve())
    assert prof.wheel_joints == ("r1_wheel_left_joint", "r1_wheel_right_joint")
    assert prof.wheel_radius == pytest.approx(RADIUS) and prof.wheel_separation == pytest.approx(SEPARATION)
    assert prof.v_max == DEFAULT_V_MAX
    assert prof.omega_max == pytest.approx(2 * DEFAULT_V_MAX / SEPARATION)
    assert prof.urdf_path().is_file() and prof.urdf_path() != urdf
    assert prof.link_role("r1_wheel_right_link") == "wheel"
    summary = prof.describe()
    assert summary["urdf"] == str(urdf.resolve())
    assert summary["derived"]["r_body_m"] == pytest.approx(prof.r_body, abs=1e-6)
    assert summary["r_body_m"] == pytest.approx(prof.r_body, abs=1e-6)


def test_given_values_win_over_derived_ones(tmp_path):
    folder, urdf = _scenario_dir(tmp_path)
    prof = parse_robot({"urdf": str(urdf), "v_max": 0.3, "omega_max": 2.0, "r_body": 0.2, "wheel_radius": 0.05,
                        "wheel_separation": 0.25, "name": "mine"}, str(folder / "run.toml"))
    assert (prof.name, prof.v_max, prof.omega_max, prof.r_body) == ("mine", 0.3, 2.0, 0.2)
    assert (prof.wheel_radius, prof.wheel_separation) == (0.05, 0.25)
    assert prof.description.r_body == pytest.approx(max(body_circumradius(), math.hypot(RADIUS, SEPARATION / 2 + 0.01)))


def test_wheel_speed_limit_sets_the_default_v_max(tmp_path):
    folder, urdf = _scenario_dir(tmp_path)
    text = urdf.read_text().replace('<axis xyz="0 0 1.0"/>', '<axis xyz="0 0 1.0"/><limit effort="1" velocity="5"/>')
    urdf.write_text(text)
    prof = parse_robot({"urdf": str(urdf)}, str(folder / "run.toml"))
    assert prof.v_max == pytest.approx(5 * RADIUS)


@pytest.mark.parametrize("table, message", [
    ({"urfd": "x.urdf"}, "robot.urdf is required"),
    ({"urdf": "r.urdf", "v_mx": 1.0}, "unknown key 'robot.v_mx'; did you mean 'v_max'?"),
    ({"urdf": "r.urdf", "v_max": -1.0}, "robot.v_max must be > 0"),
    ({"urdf": "r.urdf", "omega_max": True}, "robot.omega_max must be a number"),
    ({"urdf": "r.urdf", "wheel_joints": ["only_one"]}, "robot.wheel_joints must be two joint names"),
    ({"urdf": "r.urdf", "package_dirs": "src"}, "robot.package_dirs must be a list"),
    ({"urdf": "r.urdf", "xacro_args": {"a": [1]}}, "robot.xacro_args must be a table"),
    ({"urdf": "missing.urdf"}, "run.toml: robot.urdf = 'missing.urdf': no such file"),
    (3, "robot must be a profile name"),
    ("turtlebot4", "robot must be one of"),
])
def test_bad_tables(tmp_path, table, message):
    with pytest.raises(InputError) as err:
        parse_robot(table, str(tmp_path / "run.toml"))
    assert message in str(err.value)
    assert str(err.value).startswith(str(tmp_path))


def test_spacing_must_leave_two_centimetres_between_bodies():
    burger = ROBOT_PROFILES["turtlebot3-burger"]
    check_spacing(burger, [0.6, 2 * burger.r_body + 0.02], "run.toml")
    with pytest.raises(InputError) as err:
        check_spacing(burger, [0.6, 0.25], "run.toml")
    message = str(err.value)
    assert message.startswith("run.toml: stages[1].spacing = 0.25 m leaves 0.3 cm")
    assert "spacing >= 0.267 m" in message


def test_avoidance_range_reaches_past_a_large_body_but_not_past_the_spacing():
    burger, waffle = ROBOT_PROFILES["turtlebot3-burger"], ROBOT_PROFILES["turtlebot3-waffle-pi"]
    # small bodies keep the preset's range: the paper's robot and the Burger
    assert avoidance_range(0.5, 0.15, [1.0]) == 0.5
    assert avoidance_range(0.5, burger.r_body, [0.6]) == 0.5
    # the Waffle Pi: 2 r_body + the paper's margin, capped at the smallest spacing
    assert avoidance_range(0.5, waffle.r_body, [0.6, 0.8]) == pytest.approx(0.6)
    assert avoidance_range(0.5, waffle.r_body, [1.0]) == pytest.approx(2 * waffle.r_body + AVOID_BEYOND_BODY)
    assert avoidance_range(0.5, waffle.r_body, [1.0]) > 2 * waffle.r_body + 0.1
    # never lowered
    assert avoidance_range(0.9, waffle.r_body, [0.6]) == 0.9


def test_a_scenario_with_a_robot_table(tmp_path):
    from swarm_bullet.scenario import load_scenario

    folder, urdf = _scenario_dir(tmp_path)
    scenario = folder / "mine.toml"
    scenario.write_text(f'world = "bullet"\nrobot = {{urdf = "{urdf}", v_max = 0.25}}\n[swarm]\nn = 3\n'
                        '[[stages]]\nshape = "text:I"\nspacing = 0.8\n')
    sc = load_scenario(scenario)
    assert sc.robot.description is not None and sc.robot.v_max == 0.25
    assert sc.robot.r_body == pytest.approx(sc.robot.description.r_body)


def test_a_derived_robot_runs_in_the_bullet_world(tmp_path):
    from dataclasses import replace

    from swarm_bullet.runner import run_scenario
    from swarm_bullet.scenario import load_scenario

    folder, urdf = _scenario_dir(tmp_path)
    scenario = folder / "mine.toml"
    scenario.write_text(f'world = "bullet"\npreset = "paper-experiment"\nrobot = {{urdf = "{urdf}"}}\n'
                        '[swarm]\nn = 3\nmargin = 0.5\n[[stages]]\nshape = "text:I"\nspacing = 0.6\ntimeout = 6\n')
    sc = load_scenario(scenario)
    summary, _ = run_scenario(replace(sc, record_every=1.0))
    stage = summary["stages"][0]
    assert stage["robot_contacts"] == 0
    assert stage["min_pair_distance_m"] > 2 * sc.robot.r_body
    assert stage["final_m1"] > 0.3           # they moved towards the shape
