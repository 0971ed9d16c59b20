"""Every command on a pan-tilt head: the two shipped two-axis configs on ``sim://``.

The commands run in this process (``cli_runner.cli``) on simulated time (``clock=manual``),
so the moves take no wall time; the interactive jog runs through a pty.  What a head
cannot give is checked against scipy: the camera points its optical axis as the target
does, and the roll residual is the twist about that axis from the camera to the target.
"""

from __future__ import annotations

import csv
import json
import math
import re
from pathlib import Path
from typing import Any

import pytest
from matplotlib.image import imread
from scipy.spatial.transform import Rotation

from firmware_sim import state
from gimbalctl import load_config

from .cli_runner import cli, ok, refused
from .test_cli import Terminal
from .test_cli_servo import Plugging
from .test_servo_setup import factory, save_rig

ROOT = Path(__file__).resolve().parents[2]
HEADS = ("pan-tilt-xl430", "pan-tilt-sts3215")
AHEAD = (1.0, 0.0, 0.0)  # the optical axis, in the camera frame
TICK_DEG = 360 / 4096  # both heads' servos: a joint lands within a tick or so of its goal
NO_DISPLAY = {"DISPLAY": None, "WAYLAND_DISPLAY": None}


def config_path(head: str) -> str:
    return str(ROOT / "configs" / f"{head}.toml")


def on(head: str, *args: str, port: str = "sim://head?clock=manual") -> list[str]:
    """The global options that run a command on ``head`` on the simulator."""
    return ["--config", config_path(head), "--port", port, *args]


def run(head: str, *args: str, stdin: str | None = None) -> str:
    """``gimbalctl ARGS`` on ``head``, which must succeed: what it printed on stdout."""
    return ok(*on(head, *args), stdin=stdin)


def as_json(head: str, *args: str) -> Any:
    return json.loads(run(head, *args, "--json"))


def joints(head: str) -> list[float]:
    """The head's joints as ``status`` reads them from the servos, base to camera."""
    record = as_json(head, "status")
    assert list(record["joints_deg"]) == ["pan", "tilt"]
    return list(record["joints_deg"].values())


def rotation(wxyz: list[float]) -> Rotation:
    w, x, y, z = wxyz
    return Rotation.from_quat([x, y, z, w])


def angle_between(a: Any, b: Any) -> float:
    """Degrees between two directions."""
    cos = sum(p * q for p, q in zip(a, b, strict=True)) / math.hypot(*a) / math.hypot(*b)
    return math.degrees(math.acos(max(-1.0, min(1.0, cos))))


@pytest.fixture(params=HEADS)
def head(request: pytest.FixtureRequest) -> str:
    return str(request.param)


def test_status_shows_the_two_joints_the_pointing_and_the_roll_residual(head: str) -> None:
    run(head, "goto", "--joints", "30,-20")
    record = as_json(head, "status")  # the lean path: a plain status
    assert [s["axis"] for s in record["servos"]] == ["pan", "tilt"]
    assert record["joints_deg"] == pytest.approx({"pan": 30, "tilt": -20}, abs=2 * TICK_DEG)
    # Tilt -20° looks 20° up: the optical axis at azimuth 30°, elevation 20°.
    assert record["pointing_deg"] == pytest.approx({"azimuth": 30, "elevation": 20},
                                                   abs=2 * TICK_DEG)
    assert record["roll_residual_deg"] == 0.0
    full = json.loads(ok("-v", *on(head, "status", "--json")))  # -v: the full path
    for key in ("joints_deg", "pointing_deg", "roll_residual_deg", "sequence"):
        assert full[key] == record[key]
    lines = run(head, "status").splitlines()
    pointing = record["pointing_deg"]
    assert lines[1] == (f"pointing     azimuth {pointing['azimuth']:.2f}°  elevation "
                        f"{pointing['elevation']:.2f}°  (roll residual 0.00°: the head "
                        "cannot roll)")
    pan, tilt = record["joints_deg"].values()
    assert lines[2] == f"joints       pan {pan:.2f}°  tilt {tilt:.2f}°"
    assert lines[3] == (f"keyhole      {90 + tilt:.1f}° away (how far tilt is from where "
                        "the pan is undefined)")
    assert [line.split()[1] for line in lines[5:7]] == ["pan", "tilt"] and len(lines) == 7


TARGETS = [
    ("--euler", "30,-40,10"),
    ("--euler", "30,-95,10"),  # past the zenith: over the top, or the other branch
    ("--euler", "-120,35,-25", "--order", "zyx"),
    ("--quat", "0.8,0.3,-0.2,0.4"),
]


@pytest.mark.parametrize("target", TARGETS, ids=["euler", "zenith", "extrinsic", "quat"])
def test_goto_points_the_optical_axis_and_reports_the_roll_it_cannot_give(
        head: str, target: tuple[str, ...]) -> None:
    if target[0] == "--quat":
        w, x, y, z = map(float, target[1].split(","))
        wanted = Rotation.from_quat([x, y, z, w])
    else:
        wanted = Rotation.from_euler(target[3] if len(target) > 2 else "ZYX",
                                     [float(v) for v in target[1].split(",")], degrees=True)
    done = as_json(head, "goto", *target)
    assert list(done["joints_deg"]) == ["pan", "tilt"]
    camera = rotation(done["quaternion"])
    assert angle_between(camera.apply(AHEAD), wanted.apply(AHEAD)) < 2 * TICK_DEG
    residual = done["roll_residual_deg"]
    assert done["planned"]["roll_residual_deg"] == pytest.approx(residual, abs=1e-3)
    # The residual is the twist about the optical axis that the camera lacks.
    twist = camera * Rotation.from_rotvec([math.radians(residual), 0, 0])
    assert (twist.inv() * wanted).magnitude() < math.radians(3 * TICK_DEG)
    # What the camera really has: status reads it from the servos as the move left them.
    status = as_json(head, "status")
    assert rotation(status["quaternion"]).apply(AHEAD) == pytest.approx(camera.apply(AHEAD),
                                                                        abs=1e-3)


def test_goto_says_the_residual_in_one_line_on_the_terminal(head: str) -> None:
    out = run(head, "goto", "--euler", "30,-40,10").splitlines()
    assert out[1] == "roll residual 10.0°: a pan-tilt head cannot roll the camera"
    done = re.fullmatch(r"done: pan (\S+)°  tilt (\S+)°", out[2])
    assert done is not None, out[2]
    assert [float(v) for v in done.groups()] == pytest.approx([30, -40], abs=2 * TICK_DEG)
    assert "roll residual" not in run(head, "goto", "--euler", "10,-20,0")


def test_goto_takes_two_joint_values_and_refuses_three_with_nothing_moved(head: str) -> None:
    done = as_json(head, "goto", "--joints", "25,-15")
    assert done["joints_deg"] == pytest.approx({"pan": 25, "tilt": -15}, abs=2 * TICK_DEG)
    assert done["roll_residual_deg"] == 0.0
    before = state.load("head")
    assert before is not None
    goals = [s.read_item("Goal_Position") for s in before.servos]
    line = refused(*on(head, "goto", "--joints", "40,10,5"),
                   words="--joints: a pan-tilt head takes 2 joint angles (it cannot roll)")
    assert "[40.0, 10.0, 5.0]" in line
    after = state.load("head")
    assert after is not None
    assert [s.read_item("Goal_Position") for s in after.servos] == goals
    assert joints(head) == pytest.approx([25, -15], abs=2 * TICK_DEG)
    refused(*on(head, "goto", "--joints", "40"), words="needs 2 or 3 comma-separated numbers")


def test_look_at_has_no_roll_residual(head: str) -> None:
    out = run(head, "goto", "--look-at", "1,1,1")
    assert "roll residual" not in out
    record = as_json(head, "status")
    assert record["pointing_deg"] == pytest.approx(
        {"azimuth": 45, "elevation": math.degrees(math.atan2(1, math.sqrt(2)))}, abs=0.2)
    done = as_json(head, "goto", "--look-at", "-2,1,-0.5")
    assert done["roll_residual_deg"] == done["planned"]["roll_residual_deg"] == 0.0
    camera = rotation(done["quaternion"])
    assert angle_between(camera.apply(AHEAD), (-2, 1, -0.5)) < 2 * TICK_DEG


def test_jog_pans_and_tilts_and_refuses_roll_with_nothing_moved(head: str) -> None:
    run(head, "goto", "--joints", "0,0")
    assert as_json(head, "jog", "pan", "20")["joints_deg"]["pan"] == pytest.approx(
        20, abs=2 * TICK_DEG)
    done = as_json(head, "jog", "tilt", "10")  # positive looks down
    assert done["joints_deg"] == pytest.approx({"pan": 20, "tilt": 10}, abs=2 * TICK_DEG)
    assert done["roll_residual_deg"] == 0.0
    refused(*on(head, "jog", "roll", "5"),
            words="a pan-tilt head cannot roll the camera: jog pan or tilt")
    assert joints(head) == pytest.approx([20, 10], abs=2 * TICK_DEG)


def test_jog_about_an_axis_reports_the_residual(head: str) -> None:
    run(head, "goto", "--joints", "0,0")
    along = as_json(head, "jog", "--axis", "1,0,0", "12")  # the optical axis: roll alone
    assert along["roll_residual_deg"] == pytest.approx(12, abs=1e-3)
    assert along["joints_deg"] == pytest.approx({"pan": 0, "tilt": 0}, abs=2 * TICK_DEG)
    out = run(head, "jog", "--axis", "1,0,0", "12").splitlines()
    assert "roll residual 12.0°: a pan-tilt head cannot roll the camera" in out
    # About the camera's own up axis, tilted: the optical axis turns, and the camera's
    # up with it, which a head cannot follow.
    run(head, "goto", "--joints", "0,30")
    up = as_json(head, "jog", "--axis", "0,0,1", "20")
    expected = Rotation.from_euler("ZYX", [0, 30, 0], degrees=True) * \
        Rotation.from_rotvec([0, 0, math.radians(20)])
    camera = rotation(up["quaternion"])
    assert angle_between(camera.apply(AHEAD), expected.apply(AHEAD)) < 2 * TICK_DEG
    assert abs(up["roll_residual_deg"]) > 1.0


def test_home_and_stop(head: str) -> None:
    run(head, "goto", "--joints", "-30,25")
    done = as_json(head, "home")
    assert done["joints_deg"] == pytest.approx({"pan": 0, "tilt": 0}, abs=2 * TICK_DEG)
    assert done["planned"]["goal_deg"] == {"pan": 0.0, "tilt": 0.0}
    stopped = as_json(head, "stop")
    assert stopped["stopped"] and list(stopped["joints_deg"]) == ["pan", "tilt"]


def test_run_plays_keyframes_with_two_value_joints(head: str, tmp_path: Path) -> None:
    script = tmp_path / "move.toml"
    script.write_text('[[keyframe]]\nname = "up left"\njoints = [40, -30]\ntime = 1.0\n'
                      '[[keyframe]]\neuler = [-20, 10, 15]\ntime = 1.0\n'
                      '[[keyframe]]\nname = "there"\nlook_at = [1, -1, 0]\ntime = 1.0\n')
    record = tmp_path / "run.csv"
    out = run(head, "run", str(script), "--record", str(record)).splitlines()
    assert out[0] == "to the start: heading for up left (1/3)"
    assert out[-1].startswith("played 3 keyframes")
    assert joints(head) == pytest.approx([-45, 0], abs=2 * TICK_DEG)
    rows = list(csv.DictReader(record.read_text().splitlines()))
    pans = [float(r["goal_pan_deg"]) for r in rows]
    assert min(abs(p - 40) for p in pans) < 0.5  # it passed through the first keyframe
    done = as_json(head, "run", str(script))  # again: where it ends, as goto --json says
    assert done["joints_deg"] == pytest.approx({"pan": -45, "tilt": 0}, abs=2 * TICK_DEG)
    assert done["roll_residual_deg"] == 0.0  # the last keyframe is a look-at
    assert angle_between(rotation(done["quaternion"]).apply(AHEAD), (1, -1, 0)) < 0.2
    script.write_text("[[keyframe]]\njoints = [40, -30, 5]\n")
    refused(*on(head, "run", str(script)), words="keyframe[0].joints")


def test_follow_tracks_setpoints_and_reports_the_residual_in_json_lines(head: str) -> None:
    # On the wall clock: follow's reader is a thread of its own, which simulated time,
    # stepped as fast as the loop runs, would leave behind on a busy machine.
    wall = "sim://head"
    out = ok(*on(head, "follow", "--json", "--timeout", "1.5", port=wall),
             stdin='{"euler": [20, -30, 10]}\n').splitlines()
    lines = [json.loads(line) for line in out]
    last = lines[-1]
    assert not last["following"]  # lapsed at the end of input
    assert last["joints_deg"] == pytest.approx({"pan": 20, "tilt": -30}, abs=0.5)
    assert last["roll_residual_deg"] == pytest.approx(10, abs=0.1)
    assert all(list(line["joints_deg"]) == ["pan", "tilt"] for line in lines)
    text = ok(*on(head, "follow", "--timeout", "1.0", port=wall),
              stdin='{"joints": [-10, 15]}\n')
    assert text == "followed 1 setpoint\n"
    assert joints(head) == pytest.approx([-10, 15], abs=0.5)
    done = cli(*on(head, "follow", port=wall), stdin='{"joints": [10, 20, 3]}\n')
    assert done.returncode == 2
    assert done.stderr.strip() == ("gimbalctl: error: stdin line 1: joints: a pan-tilt head "
                                   "takes 2 joint angles (it cannot roll), got [10, 20, 3]")
    assert joints(head) == pytest.approx([-10, 15], abs=0.5)


def test_record_and_plot_have_the_two_axes_only(head: str, tmp_path: Path) -> None:
    record = tmp_path / "move.csv"
    run(head, "goto", "--euler", "-30,-50,20", "--record", str(record))
    header = record.read_text().splitlines()[0].split(",")
    assert header == ["t_s", "target_w", "target_x", "target_y", "target_z",
                      *(f"{kind}_{axis}_{unit}" for axis in ("pan", "tilt") for kind, unit in (
                          ("goal", "deg"), ("measured", "deg"), ("velocity", "dps"),
                          ("load", "pct"), ("temperature", "c"))),
                      "orientation_error_deg", "lock_distance_deg"]
    summary = json.loads(ok("plot", str(record), "--json", env=NO_DISPLAY))
    assert summary["axes"] == ["pan", "tilt"]
    assert imread(summary["png"]).shape[:2] == (1200, 900)  # two axes, four shared panels
    assert 10 < summary["peak_speed_dps"]["pan"] < 400
    assert summary["min_lock_distance_deg"] == pytest.approx(40, abs=1)  # tilt reached -50°
    text = ok("plot", str(record), "--output", str(tmp_path / "b.png"), env=NO_DISPLAY)
    assert "at least 40.0° from the keyhole" in text


def test_a_recorded_roll_the_head_cannot_give_is_no_error(head: str, tmp_path: Path) -> None:
    # A turn about the optical axis: the head stays where it points, the free roll swings
    # fast (the bus reads it where it was last sent: 10-20° a cycle behind the plan's);
    # the camera misses nothing.
    run(head, "goto", "--joints", "20,-30")
    record = tmp_path / "roll.jsonl"
    run(head, "jog", "--axis", "1,0,0", "90", "--record", str(record))
    rows = [json.loads(line) for line in record.read_text().splitlines()]
    assert len(rows) > 3
    assert max(r["orientation_error_deg"] for r in rows) < 0.01
    pans = [r["goal_pan_deg"] for r in rows]
    assert max(pans) - min(pans) < 1e-9  # the pan was never told to move


def test_calibrate_zero_here_writes_two_axes(head: str, tmp_path: Path) -> None:
    mine = tmp_path / "head.toml"
    mine.write_text(Path(config_path(head)).read_text(encoding="utf-8"), encoding="utf-8")
    port = "sim://head?clock=manual"
    ok("--config", str(mine), "--port", port, "goto", "--joints", "12,-8")
    out = tmp_path / "calibrated.toml"
    done = json.loads(ok("--config", str(mine), "--port", port, "calibrate", "--zero-here",
                         "--output", str(out), "--json"))
    assert [a["name"] for a in done["axes"]] == ["pan", "tilt"]
    calibrated = load_config(out)
    assert len(calibrated.axes) == 2
    status = json.loads(ok("--config", str(out), "--port", port, "status", "--json"))
    assert list(status["joints_deg"].values()) == pytest.approx([0, 0], abs=TICK_DEG)


def test_interactive_calibrate_marks_the_two_axes(tmp_path: Path) -> None:
    mine = tmp_path / "head.toml"
    mine.write_text(Path(config_path("pan-tilt-sts3215")).read_text(encoding="utf-8"),
                    encoding="utf-8")
    out = tmp_path / "calibrated.toml"
    term = Terminal("--config", str(mine), "--port", "sim://head", "calibrate", "--output",
                    str(out))
    right, left, enter = b"\x1b[C", b"\x1b[D", b"\r"
    answers = {  # pan: zero 10° on, limits 10° either side of it; tilt: 1° either side
        b"pan: jog to its mechanical zero": b"3" + right * 2 + enter,
        b"pan: jog to its lower limit": b"3" + left * 2 + enter,
        b"pan: jog to its upper limit": b"3" + right * 4 + enter,
        b"tilt: jog to its mechanical zero": enter,
        b"tilt: jog to its lower limit": left + enter,
        b"tilt: jog to its upper limit": right * 2 + enter,
    }
    term.answer(answers)
    assert b"roll" not in term.output
    pan, tilt = (json.loads(ok("config", "check", str(out), "--json")))["axes"]
    assert pan["zero_ticks"] == pytest.approx(2048 + 10 / TICK_DEG, abs=0.5 / TICK_DEG)
    assert (pan["min_deg"], pan["max_deg"]) == pytest.approx((-10, 10), abs=1.0)
    assert (tilt["min_deg"], tilt["max_deg"]) == pytest.approx((-1, 1), abs=1.0)


def test_doctor_checks_the_two_servos(head: str) -> None:
    checks = as_json(head, "doctor")
    assert all(c["status"] == "ok" for c in checks)
    answers = [c["message"] for c in checks if " answers: " in c["message"]]
    assert [m.split(" answers")[0] for m in answers] == ["servo 1 (pan)", "servo 2 (tilt)"]


def test_servo_setup_walks_the_two_axes(head: str) -> None:
    model = load_config(config_path(head)).axes[0].servo.model
    save_rig("sim://rig", [factory(model) for _ in range(2)])
    done = cli(*on(head, "servo", "setup", "--json", port="sim://rig?timing=none"),
               stdin=Plugging([0, 1]))
    assert done.returncode == 0, done.stderr
    report = json.loads(done.stdout)["axes"]
    assert [(a["axis"], a["now"]["id"]) for a in report] == [("pan", 1), ("tilt", 2)]
    assert done.stderr.count("connect only the") == 2
    assert "roll" not in done.stderr


def test_config_check_says_it_is_a_two_axis_head_and_where_its_keyhole_is(
        head: str, tmp_path: Path) -> None:
    text = ok("config", "check", config_path(head)).splitlines()
    assert text[2] == ("head    two axes, pan and tilt: points the optical axis, cannot roll "
                       "the camera (reported as roll_residual_deg)")
    lock = next(line for line in text if line.startswith("lock    "))
    assert lock == ("lock    keyhole when tilt is at ±90° (the camera looking straight down "
                    "or straight up): pan is undefined there (see gimbalctl analyze)")
    info = json.loads(ok("config", "check", config_path(head), "--json"))
    assert info["two_axis"] is True and [a["name"] for a in info["axes"]] == ["pan", "tilt"]
    # The words follow the geometry: a tilt-pan head looks left or right at its keyhole.
    tilt_pan = tmp_path / "tilt-pan.toml"
    source = Path(config_path(head)).read_text(encoding="utf-8")
    tilt_pan.write_text(source.replace('axis = "z"', 'axis = "Y"').replace(
        'axis = "y"', 'axis = "z"').replace('axis = "Y"', 'axis = "y"'), encoding="utf-8")
    words = json.loads(ok("config", "check", str(tilt_pan), "--json"))["gimbal_lock"]
    assert words.startswith("keyhole when tilt is at ±90° (the camera looking left or right)")


def test_a_three_axis_config_is_no_head() -> None:
    text = ok("config", "check", str(ROOT / "configs" / "sim-xm430-w350.toml"))
    assert not any(line.startswith("head ") for line in text.splitlines())
    assert "lock    gimbal lock when tilt is at ±90°" in text
    info = json.loads(ok("config", "check", str(ROOT / "configs" / "sim-xm430-w350.toml"),
                         "--json"))
    assert info["two_axis"] is False


def test_help_speaks_of_heads() -> None:
    assert "pan-tilt head" in ok("--help")
    goto = " ".join(ok("goto", "--help").split())
    assert "--joints A,B[,C]" in goto and "(two on a pan-tilt head)" in goto
    jog = " ".join(ok("jog", "--help").split())
    assert "A pan-tilt head has no roll: jog roll is refused there" in jog


def test_interactive_jog_on_a_head_says_it_cannot_roll() -> None:
    term = Terminal(*on("pan-tilt-xl430", "jog", port="sim://head"))
    try:
        term.read_until(b"q quit")
        banner = term.output
        term.type(b"]")
        term.read_until(b"the head cannot roll")
        term.type(b"3\x1b[D\x1b[D")  # step 5°, pan left twice
        term.read_until(b"pan   10.")
        term.type(b"q")
    finally:
        code = term.exit_code()
    assert code == 0, term.output.decode(errors="replace")
    assert b"arrows pan/tilt, 1-4 step" in banner and b"roll," not in banner
    assert joints("pan-tilt-xl430") == pytest.approx([10, 0], abs=0.6)
