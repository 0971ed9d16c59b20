"""What a newcomer meets in the first hour: the words, the hints and the records, as the
command line gives them (in this process: see cli_runner)."""

from __future__ import annotations

import json
import signal
import subprocess
from pathlib import Path

import pytest

from .cli_runner import cli, command, ok, refused

ROOT = Path(__file__).resolve().parents[2]
CONFIGS = ROOT / "configs"


def test_status_names_the_branch_the_joints_are_on_beside_the_canonical_angles() -> None:
    ok("goto", "--joints", "0,95,0")
    lines = ok("status").splitlines()
    assert "ZYX = (180.00, 84.9" in lines[0] and "(joints' branch 0.00, 95.0" in lines[0]
    assert lines[1].startswith("pointing     azimuth 180.00°  elevation -84.9")
    assert lines[3].startswith("gimbal lock  ")
    assert lines[3].endswith("° away (how far tilt is from its singular angle)")
    ok("goto", "--joints", "30,-20,10")
    assert ok("status").splitlines()[0].endswith(")°")  # the joints' own branch: no note


def test_records_have_no_negative_zero_and_loop_periods_in_ms_or_null() -> None:
    ok("goto", "--joints", "0,-0.00001,0")
    text = ok("status", "--json")
    assert "-0.0," not in text and "-0.0\n" not in text
    loop = json.loads(text)["loop"]
    assert loop == {"cycles": 0, "rate_hz": 100.0, "period_p50_ms": None,
                    "period_p99_ms": None, "period_max_ms": None, "overruns": 0}


def test_a_missing_device_says_the_simulator_would_run_the_config() -> None:
    for config in ("ax12a-protocol1.toml", "sts3215-so100.toml"):
        line = refused("--config", str(CONFIGS / config), "status", words="cannot open port")
        assert line.endswith("No such file or directory (no servos plugged in yet? "
                             "--port sim://NAME runs it on the simulator)")
        ok("--config", str(CONFIGS / config), "--port", f"sim://{config[:5]}", "status")


def test_a_bad_sim_name_is_named_as_given_without_the_servos_the_config_filled_in() -> None:
    line = refused("--port", "sim://bad~name", "status", words="bad sim bus name")
    assert "cannot open port sim://bad~name:" in line and "servos=" not in line


def test_a_fresh_ax12a_rig_starts_at_zero() -> None:
    status = json.loads(ok("--config", str(CONFIGS / "ax12a-protocol1.toml"), "--port",
                           "sim://ax", "status", "--json"))
    assert status["joints_deg"] == {"pan": 0.0, "tilt": 0.0, "roll": 0.0}


@pytest.mark.parametrize(("words", "said"), [
    (["bogus", "5"], "unknown axis 'bogus': name one of pan, tilt, roll (or pitch, yaw)"),
    (["Pan", "5"], "unknown axis 'Pan'"),
    (["pan"], "give AXIS (pan, tilt or roll) and DEGREES, e.g. jog pan 10")])
def test_jog_says_what_was_wrong_with_its_axis(words: list[str], said: str) -> None:
    refused("jog", *words, words=said)


def test_yaw_and_pitch_name_pan_and_tilt_on_any_rig() -> None:
    ok("jog", "pitch", "10")
    ok("jog", "yaw", "-20")
    joints = json.loads(ok("status", "--json"))["joints_deg"]
    assert joints["pan"] == pytest.approx(-20.0, abs=0.5)
    assert joints["tilt"] == pytest.approx(10.0, abs=0.5)


def test_the_wording_a_newcomer_reads() -> None:
    refused("torque", "maybe", words="Invalid value for 'STATE': 'maybe' is not one of 'on'")
    refused("run", "/no/such.toml", words="/no/such.toml: cannot read keyframe file:")
    assert ok("follow", stdin='{"euler": [1, 0, 0]}\n').endswith("followed 1 setpoint\n")
    listing = ok("--help").split("Commands:")[1]
    assert "..." not in listing  # each summary whole, wrapped, not cut mid-sentence
    assert "servos' reply delay." in listing
    report = ok("analyze")
    assert "pan-tilt-roll (ZYX, yours)" in report and "yaw-pitch-roll" not in report


def test_config_check_shows_every_table() -> None:
    info = json.loads(ok("config", "check", str(CONFIGS / "sim-xm430-w350.toml"), "--json"))
    assert info["control"]["follow_timeout_s"] == 1.0
    assert info["analysis"]["region"] == "pan=any, tilt=-30..90, roll=-20..20"
    assert info["mavlink"]["connection"] is None and info["mavlink"]["component_id"] == 154
    text = ok("config", "check", str(CONFIGS / "sim-xm430-w350.toml")).splitlines()
    assert [line.split()[0] for line in text[-3:]] == ["control", "analyze", "mavlink"]


def test_serve_where_prints_the_socket_and_says_whether_a_serve_answers(
        runtime_dir: Path) -> None:
    done = cli("--port", "sim://nobody", "serve", "--where")
    assert done.returncode == 1
    assert done.stdout.strip().startswith(f"{runtime_dir}/gimbalctl/sim_nobody-")
    assert done.stdout.strip().endswith(".sock")


def test_a_signal_ends_a_command_that_only_looks_without_saying_it_stopped_the_gimbal(
        ) -> None:
    proc = subprocess.Popen(command("status", "--watch", "--json"), stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)
    assert proc.stdout is not None
    assert '"quaternion"' in proc.stdout.readline()  # watching
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=30)
    assert proc.returncode == 143
    assert err.strip() == "gimbalctl: SIGTERM"


@pytest.mark.parametrize(("args", "word"), [
    (["status"], "status"), (["--port", "sim://x", "-v", "goto", "--joints", "1,2,3"], "goto"),
    (["--config", "status", "jog"], "jog"), (["--version"], None)])
def test_the_command_word_is_found_past_the_groups_options(args: list[str],
                                                            word: str | None) -> None:
    from gimbalctl.cli.app import command_of

    assert command_of(args) == word
