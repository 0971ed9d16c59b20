"""Gimbal-lock analysis: lock sets, region scores, ranking, reachability, JSON and the map.

Known answers come from the geometry: a mechanism locks when its last joint's
axis (fixed in the camera) lines up with its first joint's axis (fixed in the
base), so the distance to lock is the angle between those two axes, up to sign,
computed here with Quaternion.rotate and no Euler decomposition.  Joint rates
are measured by finite differences through GimbalModel.solve.
"""

from __future__ import annotations

import importlib.util
import json
import math
import random
import subprocess
import sys
from pathlib import Path

import pytest

from gimbalctl import GimbalModel, Joint, Quaternion, default_config, load_config
from gimbalctl.analysis.lock import (
    AMPLIFICATION_CAP,
    attitude_quaternion,
    lock_set,
    pointing_map,
    rate_amplification,
    sphere_near_lock,
)
from gimbalctl.analysis.ranking import HEAD_ORDERS, ORDERS, compare_orders, score_order
from gimbalctl.analysis.report import analyze, reachable_map
from gimbalctl.cli.lock_report import lock_lines, report_lines
from gimbalctl.orientation.euler import EulerSequence, pointing_problem
from gimbalctl.orientation.region import Region
from gimbalctl.plain import as_dict
from tests.gimbalctl.cli_runner import ok, refused

CONFIGS = Path(__file__).resolve().parents[2] / "configs"
UNIT = {"x": (1.0, 0.0, 0.0), "y": (0.0, 1.0, 0.0), "z": (0.0, 0.0, 1.0)}
LOOK_DOWN_REGION = "pan=any, tilt=-30..90, roll=-20..20"


def geometric_distance_deg(sequence: str, q: Quaternion) -> float:
    """Angle between the camera's last-joint axis and the base's first-joint axis, up to sign."""
    camera = q.rotate(UNIT[sequence[2].lower()])
    base = UNIT[sequence[0].lower()]
    cosine = abs(sum(a * b for a, b in zip(camera, base, strict=True)))
    return math.degrees(math.acos(min(1.0, cosine)))


def single(pan: float, tilt: float, roll: float) -> Region:
    return Region((pan, pan), (tilt, tilt), (roll, roll))


# -- where the lock lies ----------------------------------------------------------


def test_pan_tilt_roll_locks_looking_straight_up_or_down() -> None:
    lock = lock_set("ZYX")
    assert (lock.middle_axis, lock.lock_deg) == ("y", (90.0, -90.0))
    assert (lock.camera_axis, lock.base_axis) == ("x", "z")
    assert lock.attitude == "tilt ±90°"
    assert lock.text == "the camera looking straight down or straight up"


def test_yaw_roll_pitch_locks_when_the_camera_rolls_90() -> None:
    lock = lock_set("ZXY")
    assert (lock.middle_axis, lock.lock_deg) == ("x", (90.0, -90.0))
    assert (lock.camera_axis, lock.base_axis) == ("y", "z")
    assert lock.attitude == "roll ±90° at tilt 0°"


def test_yaw_tilt_yaw_locks_at_tilt_0_and_180() -> None:
    lock = lock_set("ZYZ")
    assert (lock.middle_axis, lock.lock_deg) == ("y", (0.0, 180.0))
    assert (lock.camera_axis, lock.base_axis) == ("z", "z")
    assert lock.attitude == "roll 0° or 180° at tilt 0°"
    assert "top-bottom axis pointing straight up or straight down" in lock.text
    assert "0° or 180°" in lock_lines(lock)[0]


@pytest.mark.parametrize("order", ORDERS)
def test_lock_words_match_the_geometry(order: str) -> None:
    """With the middle joint at a lock value and the outer joints anywhere, the named
    camera axis lies along the named base axis, in the directions the words give."""
    lock = lock_set(order)
    seq = EulerSequence.parse(order)
    rng = random.Random(order)
    directions = {"x": ("forward", "backward"), "y": ("left", "right"),
                  "z": ("straight up", "straight down")}
    assert lock.camera_axis == order[2].lower() and lock.base_axis == order[0].lower()
    for middle in seq.lock_middle:
        for _ in range(5):
            q = Quaternion(*seq.to_quaternion(rng.uniform(-math.pi, math.pi), middle,
                                              rng.uniform(-math.pi, math.pi)))
            along = q.rotate(UNIT[lock.camera_axis])
            index = "xyz".index(lock.base_axis)
            assert abs(along[index]) == pytest.approx(1.0, abs=1e-12)
            word = directions[lock.base_axis][0 if along[index] > 0 else 1]
            assert word in lock.text


def test_lock_set_refuses_extrinsic_sequences() -> None:
    with pytest.raises(ValueError, match="intrinsic"):
        lock_set("zyx")


# -- distance to lock and rate amplification ------------------------------------


@pytest.mark.parametrize("order", ["ZYX", "ZXY", "ZYZ", "XZY", "YXY"])
def test_distance_to_lock_is_the_angle_between_the_outer_axes(order: str) -> None:
    rng = random.Random(7)
    for _ in range(20):
        attitude = (rng.uniform(-180, 180), rng.uniform(-90, 90), rng.uniform(-180, 180))
        score = score_order(order, single(*attitude))
        expected = geometric_distance_deg(order, attitude_quaternion(*attitude))
        assert score.min_distance_deg == pytest.approx(expected, abs=1e-7)
        assert score.worst_attitude_deg == attitude


def test_positive_tilt_looks_down() -> None:
    optical = attitude_quaternion(0.0, 30.0, 0.0).rotate((1.0, 0.0, 0.0))
    assert optical == pytest.approx((math.cos(math.radians(30.0)), 0.0, -0.5))


def outer_joint_rate_norms(model: GimbalModel, q: Quaternion, step: float = 1e-6,
                           ) -> list[float]:
    """Joint rates of the outer joints per unit camera rate, worst direction, by finite
    differences: solve after small turns about the camera's three axes, then the norm of
    each outer joint's row of the measured rate matrix."""
    joints = model.solve(q)
    columns = []
    for axis in UNIT.values():
        moved = model.solve(q * Quaternion.from_axis_angle(axis, step), current=joints)
        columns.append([(b - a) / step for a, b in zip(joints, moved, strict=True)])
    return [math.sqrt(sum(column[n] ** 2 for column in columns)) for n in (0, 2)]


@pytest.mark.parametrize(("order", "joints_deg"), [
    ("ZYX", (30.0, 80.0, 10.0)),
    ("ZYX", (-100.0, -87.0, 40.0)),
    ("ZXY", (10.0, 85.0, 60.0)),
    ("ZYZ", (45.0, 8.0, -20.0)),
    ("XZY", (5.0, 70.0, 5.0)),
])
def test_amplification_matches_finite_difference_joint_rates(
        order: str, joints_deg: tuple[float, float, float]) -> None:
    model = GimbalModel([Joint(f"j{n}", a.lower(), -2 * math.pi, 2 * math.pi)
                         for n, a in enumerate(order)])
    q = model.forward([math.radians(a) for a in joints_deg])
    distance = EulerSequence.parse(order).lock_distance(math.radians(joints_deg[1]))
    measured = outer_joint_rate_norms(model, q)
    predicted = rate_amplification(distance)
    assert predicted > 1.5  # these poses are near the lock, where it matters
    assert measured == pytest.approx([predicted, predicted], rel=1e-4)


def test_amplification_is_capped_at_the_lock() -> None:
    assert rate_amplification(0.0) == AMPLIFICATION_CAP
    score = score_order("ZYX", single(0.0, 90.0, 0.0))
    assert score.amplification_capped and score.worst_amplification == AMPLIFICATION_CAP
    assert not score_order("ZYX", single(0.0, 60.0, 0.0)).amplification_capped


@pytest.mark.parametrize("order", ["ZYX", "XZY"])
def test_share_near_lock_on_the_grid_approaches_the_closed_form(order: str) -> None:
    grid = dict(score_order(order, Region.full(), step_deg=6.0).fraction_near_lock)
    exact = dict(sphere_near_lock())
    assert exact[2.0] == pytest.approx(1.0 - math.cos(math.radians(30.0)))
    assert grid[2.0] == pytest.approx(exact[2.0], abs=0.02)


def test_pointing_map_of_pan_tilt_roll_depends_on_tilt_alone() -> None:
    grid = pointing_map("ZYX", step_deg=15.0)
    for tilt, row in zip(grid.tilts_deg, grid.distance_deg, strict=True):
        assert row == pytest.approx([90.0 - abs(tilt)] * len(row), abs=1e-7)
    assert grid.amplification()[0][0] == AMPLIFICATION_CAP


# -- reachability ---------------------------------------------------------------


def test_a_tilt_limit_leaves_the_steep_attitudes_out_of_reach() -> None:
    """Pan-tilt-roll with tilt limited to ±45° reaches exactly the attitudes with
    |tilt| ≤ 45° (the other branch needs tilt 180° - t): 1 - sin 45° is out of reach."""
    model = GimbalModel([Joint("pan", "z", -math.pi, math.pi),
                         Joint("tilt", "y", -math.pi / 4, math.pi / 4),
                         Joint("roll", "x", -math.pi, math.pi)])
    analysis = analyze(model)
    assert analysis.unreachable_fraction == pytest.approx(1 - math.sin(math.pi / 4), abs=0.03)
    assert [name for name, _ in analysis.blocked_by] == ["tilt"]
    assert analysis.unreachable_tilts_deg == ((-90.0, -50.0), (50.0, 90.0))
    assert any("out of reach" in line for line in report_lines(analysis))


def test_region_reachability_under_per_position_limits() -> None:
    region = Region.parse("pan=any, tilt=0..90, roll=0")
    limits = [(-180.0, 180.0), (-45.0, 45.0), (-180.0, 180.0)]
    # Pan-tilt-roll needs the middle joint (tilt) up to 90°: above 45° is blocked, and
    # the share of 0..45° among 0..90° is sin 45° by the attitude measure (cos tilt).
    zyx = score_order("ZYX", region, limits, step_deg=5.0)
    assert zyx.reachable_fraction == pytest.approx(math.sin(math.pi / 4), abs=0.04)
    assert zyx.blocked_by[0][0] == "joint 2 (y)"
    # Yaw-roll-pitch keeps its middle joint (roll) at 0° and pitches with the last joint.
    zxy = score_order("ZXY", region, limits, step_deg=5.0)
    assert zxy.reachable_fraction == 1.0 and zxy.blocked_by == ()


# -- regions and the ranking of axis orders -------------------------------------


def test_ranking_puts_a_lock_free_order_first_for_looking_down() -> None:
    ranking = compare_orders(Region.parse(LOOK_DOWN_REGION))
    assert sorted(s.sequence for s in ranking) == sorted(ORDERS)
    assert ranking[0].sequence == "ZXY"
    assert ranking[0].min_distance_deg == pytest.approx(70.0)
    zyx = next(s for s in ranking if s.sequence == "ZYX")
    assert zyx.reaches_lock and zyx.worst_attitude_deg[1] == 90.0
    distances = [round(s.min_distance_deg, 2) for s in ranking]
    assert distances == sorted(distances, reverse=True)


def test_ranking_follows_the_region_not_a_fixed_preference() -> None:
    """A level camera rolled up to ±90° is the trap for yaw-roll-pitch, not for pan-tilt-roll."""
    ranking = [s.sequence for s in compare_orders(Region.parse("tilt=-30..30, roll=±90"))]
    assert ranking.index("ZYX") < ranking.index("ZXY")
    best = compare_orders(Region.parse("tilt=-30..30, roll=±90"))[0]
    assert best.min_distance_deg >= 60.0 - 1e-9


def test_analysis_of_pan_tilt_roll_shows_the_trap_and_the_fix() -> None:
    analysis = analyze(default_config(), Region.parse(LOOK_DOWN_REGION))
    assert analysis.sequence == "ZYX"
    assert analysis.in_region is not None and analysis.in_region.reaches_lock
    assert analysis.ranking[0].sequence == "ZXY"
    text = analysis.recommendation
    assert text.startswith("recommended: yaw-roll-pitch (ZXY) keeps the lock at roll ±90°")
    assert "70° outside your region" in text
    assert "your pan-tilt-roll (ZYX) reaches lock when looking straight down" in text
    assert text in report_lines(analysis)


def test_analysis_keeps_a_mechanism_that_is_already_best() -> None:
    analysis = analyze(load_config(CONFIGS / "yaw-roll-pitch.toml"),
                       Region.parse(LOOK_DOWN_REGION))
    assert analysis.recommendation.startswith("keep your yaw-roll-pitch (ZXY)")
    assert analysis.in_region is not None
    assert analysis.in_region.min_distance_deg == pytest.approx(70.0)


@pytest.mark.parametrize(("text", "expected"), [
    ("pan=any, tilt=-30..90, roll=-20..20", ((-180.0, 180.0), (-30.0, 90.0), (-20.0, 20.0))),
    ("roll=±20", ((-180.0, 180.0), (-90.0, 90.0), (-20.0, 20.0))),
    ("tilt = 45, roll = +-5.5", ((-180.0, 180.0), (45.0, 45.0), (-5.5, 5.5))),
    ("pan=0..90", ((0.0, 90.0), (-90.0, 90.0), (0.0, 0.0))),
])
def test_region_parse(text: str, expected: tuple[tuple[float, float], ...]) -> None:
    region = Region.parse(text)
    assert (region.pan, region.tilt, region.roll) == expected


@pytest.mark.parametrize(("text", "names"), [
    ("pan=any, tilt=-30..", "tilt=-30.."),
    ("yaw=5", "yaw=5"),
    ("tilt=-100..90", "tilt"),
    ("roll=20..-20", "roll: 20..-20 is not a range"),
    ("pan=1, pan=2", "pan=2"),
    ("pan=-180..270", "pan"),
    ("tilt", "tilt"),
])
def test_region_parse_errors_name_the_bad_part(text: str, names: str) -> None:
    with pytest.raises(ValueError) as info:
        Region.parse(text)
    message = str(info.value)
    assert names in message and "\n" not in message


def test_region_samples_cover_the_measure_of_attitudes() -> None:
    """Weights follow cos(tilt): the cells above tilt 30° (35°..90°) hold 1 - sin 35°."""
    region = Region.parse("tilt=0..90, roll=any")
    samples = region.samples(10.0)
    assert sum(w for _, w in samples) == pytest.approx(1.0)
    steep = sum(w for (_, tilt, _), w in samples if tilt > 30.0)
    assert steep == pytest.approx(1.0 - math.sin(math.radians(35.0)), abs=1e-12)
    assert {a[1] for a, _ in samples} >= {0.0, 90.0}


# -- output -----------------------------------------------------------------------


def test_analysis_round_trips_through_json() -> None:
    analysis = analyze(default_config(), Region.parse(LOOK_DOWN_REGION))
    data = as_dict(analysis)
    assert json.loads(json.dumps(data, allow_nan=False)) == data
    assert data["sequence"] == "ZYX"
    assert data["region"] == {"pan": [-180.0, 180.0], "tilt": [-30.0, 90.0],
                              "roll": [-20.0, 20.0]}
    ranking = data["ranking"]
    assert isinstance(ranking, list) and ranking[0]["sequence"] == "ZXY"
    assert ranking[0]["lock"]["attitude"] == "roll ±90° at tilt 0°"


def test_core_analysis_imports_no_plotting_or_numerics() -> None:
    code = ("import sys, json, gimbalctl.analysis.report; "
            "print(json.dumps(sorted(m.split('.')[0] for m in sys.modules)))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True).stdout
    assert not set(json.loads(out)) & {"matplotlib", "numpy", "scipy"}


def test_region_stands_alone_and_the_config_needs_no_analysis() -> None:
    code = ("import sys, json, gimbalctl.orientation.region; a = sorted(m for m in sys.modules "
            "if m.startswith('gimbalctl')); import gimbalctl.config.rig; "
            "print(json.dumps([a, 'gimbalctl.analysis.report' in sys.modules]))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True).stdout
    assert json.loads(out) == [
        ["gimbalctl", "gimbalctl.orientation", "gimbalctl.orientation.region"], False]


def test_plot_map_writes_a_png(tmp_path: Path) -> None:
    pytest.importorskip("matplotlib")
    from matplotlib.image import imread

    from gimbalctl.plot.lock_map import plot_map

    analysis = analyze(default_config(), Region.parse(LOOK_DOWN_REGION))
    for quantity in ("distance", "amplification"):
        path = tmp_path / f"{quantity}.png"
        plot_map(analysis, path, quantity, step_deg=5.0)
        assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
        image = imread(path)
        assert image.shape[0] > 100 and image.shape[1] > 100
    with pytest.raises(ValueError, match="quantity"):
        plot_map(analysis, tmp_path / "bad.png", "speed")


# -- two-axis heads: the keyhole and the mountings ------------------------------------

HEADS = [CONFIGS / "pan-tilt-xl430.toml", CONFIGS / "pan-tilt-sts3215.toml"]
FORWARD_DOME = "pan=-60..60, tilt=-30..90"  # ahead and below, out to 60° either side


def head_model(order: str) -> GimbalModel:
    return GimbalModel([Joint(f"j{n}", a.lower(), -2 * math.pi, 2 * math.pi)
                        for n, a in enumerate(order[:2])])


def test_the_head_mountings_are_the_pairs_a_config_accepts() -> None:
    accepted = {a + b + "X" for a in "XYZ" for b in "XYZ"
                if a != b and pointing_problem(a.lower(), b.lower()) is None}
    assert set(HEAD_ORDERS) == accepted == {"ZYX", "YZX", "XYX", "XZX"}


@pytest.mark.parametrize("order", HEAD_ORDERS)
def test_a_heads_keyhole_is_where_the_optical_axis_lies_along_the_base_joint(
        order: str) -> None:
    """At the keyhole the camera points along the base joint's axis, whatever the base
    joint's angle (it is undefined there): the words say which way."""
    lock = lock_set(order)
    model = head_model(order)
    rng = random.Random(order)
    assert (lock.camera_axis, lock.base_axis) == ("x", order[0].lower())
    directions = {"x": ("forward", "backward"), "y": ("left", "right"),
                  "z": ("straight up", "straight down")}
    index = "xyz".index(lock.base_axis)
    for middle in model.sequence.lock_middle:
        for _ in range(5):
            optical = model.pointing((rng.uniform(-math.pi, math.pi), middle))
            assert abs(optical[index]) == pytest.approx(1.0, abs=1e-12)
            assert directions[lock.base_axis][0 if optical[index] > 0 else 1] in lock.text
    line = lock_lines(lock, "its middle joint b", keyhole_of="a")[0]
    assert line.startswith(f"{order[:2]}: keyhole with its middle joint b")
    assert line.endswith("a is undefined there")


@pytest.mark.parametrize("order", HEAD_ORDERS)
def test_a_heads_distance_to_the_keyhole_depends_on_where_it_points_alone(order: str) -> None:
    rng = random.Random(11)
    for _ in range(20):
        pan, tilt = rng.uniform(-180, 180), rng.uniform(-90, 90)
        distances = {round(geometric_distance_deg(order, attitude_quaternion(pan, tilt, roll)),
                           9) for roll in (-150.0, -20.0, 0.0, 75.0)}
        assert len(distances) == 1  # a turn about the optical axis leaves it where it is
        score = score_order(order, single(pan, tilt, 33.0), two_axis=True)
        assert score.min_distance_deg == pytest.approx(distances.pop(), abs=1e-7)
        assert score.worst_attitude_deg == (pan, tilt, 0.0)
        assert score.label == "-".join({"X": "roll", "Y": "pitch", "Z": "yaw"}[a]
                                       for a in order[:2])


def test_a_heads_rates_near_the_keyhole_are_the_pan_swinging_round() -> None:
    """The amplification a head is scored by is its base joint's rate per unit turn of the
    optical axis across the keyhole: measured by finite differences through the solver."""
    model = GimbalModel.from_config(load_config(HEADS[0]))
    for tilt in (-80.0, -87.0, 84.0):
        joints = (math.radians(30.0), math.radians(tilt))
        q = model.forward(joints)
        solved = model.solve(q, joints)
        step = 1e-6
        turned = model.solve(q * Quaternion.from_axis_angle((0.0, 0.0, 1.0), step), solved)
        rate = abs(turned[0] - solved[0]) / step  # the optical axis turned across
        distance = math.radians(90.0 - abs(tilt))
        assert rate == pytest.approx(rate_amplification(distance), rel=1e-4)


def test_analysis_of_a_pan_tilt_head_ranks_the_four_mountings() -> None:
    analysis = analyze(load_config(HEADS[0]), Region.parse(FORWARD_DOME))
    assert analysis.two_axis and analysis.sequence == "ZYX"
    assert analysis.joints == ("pan", "tilt")
    assert analysis.limits_deg == ((-180.0, 180.0), (-110.0, 90.0))
    assert analysis.in_region is not None and analysis.in_region.reaches_lock
    assert sorted(s.sequence for s in analysis.ranking) == sorted(HEAD_ORDERS)
    best = analysis.ranking[0]
    assert best.sequence == "YZX"
    assert best.min_distance_deg == pytest.approx(30.0)  # looking left or right at pan ±90°
    for score in analysis.ranking[1:]:  # the others' keyholes lie in the dome
        assert score.reaches_lock
    text = analysis.recommendation
    assert text.startswith("recommended: pitch-yaw (YZ) keeps its keyhole at pan ±90° at "
                           "tilt 0°, 30° outside your region")
    assert "your pan-tilt (ZY) reaches the keyhole when looking straight down" in text
    lines = report_lines(analysis)
    assert lines[0] == "pan-tilt head, XL430-W250: pan-tilt (ZY), a two-axis head"
    assert lines[1].startswith("ZY: keyhole with its middle joint tilt (y) at ±90°: the "
                               "camera looking straight down or straight up")
    assert "mountings for this region, best first:" in lines
    assert "   2. pan-tilt (ZY, yours): 0.0° from keyhole" in "\n".join(lines)
    assert not any("roll" in line for line in lines if "nearest the keyhole" in line)


def test_a_heads_tilt_and_pan_limits_leave_their_directions_out_of_reach() -> None:
    """The STS3215 head tilts from -90° (the zenith) to 45° below the horizon and pans
    ±175°: every direction more than 45° below the horizon is out of reach, and of the
    others the 10° of azimuth behind it."""
    analysis = analyze(load_config(HEADS[1]))
    reached = (1.0 + math.sin(math.radians(45.0))) / 2 * 350.0 / 360.0
    assert analysis.unreachable_fraction == pytest.approx(1.0 - reached, abs=0.01)
    assert [name for name, _ in analysis.blocked_by] == ["tilt", "pan"]
    assert any("out of reach at some pan for tilt" in line for line in report_lines(analysis))
    reach = reachable_map(analysis, (0.0, 90.0, 178.0), (-90.0, 0.0, 40.0, 50.0, 90.0))
    assert reach == ((True, True, True), (True, True, False), (True, True, False),
                     (False, False, False), (False, False, False))


def test_a_heads_region_is_its_pointing_directions_the_roll_left_out() -> None:
    config = load_config(HEADS[1])
    rolled = analyze(config, Region.parse(FORWARD_DOME + ", roll=±30"))
    level = analyze(config, Region.parse(FORWARD_DOME))
    assert rolled.in_region == level.in_region and rolled.ranking == level.ranking
    assert any("so the roll range is left out" in line for line in report_lines(rolled))
    assert not any("left out" in line for line in report_lines(level))


def test_a_heads_analysis_round_trips_through_json() -> None:
    data = as_dict(analyze(load_config(HEADS[1]), Region.parse("tilt=-90..-30")))
    assert json.loads(json.dumps(data, allow_nan=False)) == data
    assert data["two_axis"] is True and data["joints"] == ["pan", "tilt"]
    assert data["limits_deg"] == [[-175.0, 175.0], [-90.0, 45.0]]
    ranking = data["ranking"]
    assert sorted(entry["sequence"] for entry in ranking) == sorted(HEAD_ORDERS)
    assert all(entry["two_axis"] for entry in ranking)
    assert data["in_region"]["worst_attitude_deg"][1] == -90.0  # the zenith, in the region


def test_the_map_of_a_head_draws_its_keyhole(tmp_path: Path) -> None:
    pytest.importorskip("matplotlib")
    from matplotlib.image import imread

    from gimbalctl.plot.lock_map import plot_map

    analysis = analyze(load_config(HEADS[1]), Region.parse(FORWARD_DOME))
    path = tmp_path / "head.png"
    plot_map(analysis, path, step_deg=5.0, roll_deg=40.0)  # a head's map has no roll
    image = imread(path)
    assert image.shape[0] > 100 and image.shape[1] > 100


@pytest.mark.parametrize("head", HEADS, ids=lambda path: path.stem)
def test_gimbalctl_analyze_on_a_head(head: Path, tmp_path: Path) -> None:
    """The command on each shipped head: text, --json and the map, the region given as
    for three axes (a roll in it left out), a bad region refused naming it."""
    region = "pan=-60..60, tilt=-30..90, roll=±10"
    text = ok("--config", str(head), "analyze", "--region", region).splitlines()
    assert text[0].endswith("pan-tilt (ZY), a two-axis head")
    assert text[1].startswith("ZY: keyhole with its middle joint tilt (y) at ±90°")
    assert "mountings for this region, best first:" in text
    assert text[-1].startswith("recommended: pitch-yaw (YZ) keeps its keyhole")
    data = json.loads(ok("--config", str(head), "analyze", "--json", "--region", region))
    assert data["two_axis"] is True and data["ranking"][0]["sequence"] == "YZX"
    assert data["region"]["roll"] == [-10.0, 10.0]
    if importlib.util.find_spec("matplotlib") is not None:
        image = tmp_path / "keyhole.png"
        out = ok("--config", str(head), "analyze", "--plot", str(image))
        assert image.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
        assert out.splitlines()[-1] == f"map written to {image}"
    refused("--config", str(head), "analyze", "--region", "tilt=-30..100",
            words="--region: region tilt: -30..100 leaves -90..90")
