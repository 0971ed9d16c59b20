"""The command line's own layer: every bad input is exit 2 and one line naming the option or
key, the help and usage a new user sees, the config's axis names, the user config under
XDG_CONFIG_HOME, -v's log, and Ctrl-C at start-up.  The commands run in this process
(``cli_runner.cli``); the console script itself, Ctrl-C and ``--watch`` run real processes."""

from __future__ import annotations

import itertools
import json
import signal
import subprocess
import textwrap
from pathlib import Path

import pytest

from .cli_runner import cli, command, ok, refused, spawn

ROOT = Path(__file__).resolve().parents[2]
YRP = str(ROOT / "configs" / "yaw-roll-pitch.toml")


def write_config(path: Path, **changes: str) -> Path:
    """The shipped sim config with some ``key = value`` lines replaced."""
    text = (ROOT / "configs" / "sim-xm430-w350.toml").read_text()
    for key, value in changes.items():
        before, sep, after = text.partition(f"\n{key} = ")
        assert sep, key
        text = before + f"\n{key} = {value}\n" + after.partition("\n")[2]
    path.write_text(text)
    return path


@pytest.mark.parametrize(("args", "words"), [
    (("goto", "--euler=1e300,0,0"), "'--euler': 1e300 is outside"),
    (("goto", "--euler=1_0,0,0"), "'--euler': '1_0' is not a number"),
    (("goto", "--euler=\u0661\u0660,0,0"), "'--euler'"),  # Arabic-Indic digits
    (("goto", "--joints=\uff11,0,0"), "'--joints'"),  # a full-width 1
    (("goto", "--quat=1e308,1e308,1e308,1e308"), "'--quat': 1e308 is outside"),
    (("goto", "--quat=1e-300,0,0,0"), "--quat: the zero quaternion"),
    (("goto", "--look-at=1.5e308,1.5e308,1.5e308"), "'--look-at': 1.5e308 is outside"),
    (("goto", "--look-at=1e-9,0,0"), "--look-at: the point is where the camera is"),
    (("goto", "--euler=0,0,0", "--speed", "inf"), "'--speed': 'inf' is not a number"),
    (("goto", "--euler=0,0,0", "--duration", "0"), "'--duration': must be a positive"),
    (("goto", "--euler=0,0,0", "--duration", "1e9"), "'--duration': 1e9 is outside"),
    (("jog", "--axis", "1e200,0,0", "10"), "'--axis': 1e200 is outside"),
    (("jog", "pan", "1e400"), "DEGREES: '1e400' is not finite"),
    (("scan", "--baud", "99999999999999999999"), "'--baud': 99999999999999999999 is outside"),
    (("scan", "--baud", "1_000_000"), "'--baud': '1_000_000' is not a whole number"),
    (("servo", "read", "1_0", "ID"), "'ID': '1_0' is not a whole number"),
    (("torque",), "Missing argument"),
])
def test_bad_input_is_exit_2_and_one_line_naming_the_option(args: tuple[str, ...],
                                                            words: str) -> None:
    refused("--port", "sim://inputs", *args, words=words)


def test_bad_config_values_name_the_file_and_key(tmp_path: Path) -> None:
    tiny = write_config(tmp_path / "tiny.toml", max_speed_dps="5e-324")
    refused("--config", str(tiny), "status",
            words=f"{tiny}: axes[0].max_speed_dps: 4.94066e-324 is outside the sane range")
    huge = tmp_path / "huge.toml"
    huge.write_text("# padding\n" * 200_000)
    refused("--config", str(huge), "status", words=f"{huge}: larger than 1 MB")
    refused("config", "check", str(huge), words="larger than 1 MB")
    refused("--config", "/dev/zero", "status", words="/dev/zero: larger than 1 MB")
    refused("run", "/dev/zero", words="/dev/zero: larger than 1 MB: too big for a keyframe file")


def test_bare_command_prints_usage_not_an_error() -> None:
    done = spawn(script=True)  # the console script itself, as a new user first types it
    assert done.returncode == 0
    assert done.stdout.startswith("Usage: gimbalctl")
    assert "error" not in done.stdout + done.stderr


def test_help_names_the_environment_and_the_exit_codes() -> None:
    out = ok("--help")
    for words in ("GIMBALCTL_CONFIG", "GIMBALCTL_PORT", "XDG_CONFIG_HOME", "130 Ctrl-C",
                  "4 not confirmed"):
        assert words in out


def test_doctor_on_a_missing_device_is_bad_input_in_one_line() -> None:
    line = refused("--port", "/dev/ttyGIMBALCTL-NONE", "doctor",
                   words="/dev/ttyGIMBALCTL-NONE does not exist")
    assert line.count("/dev/ttyGIMBALCTL-NONE") == 1
    line = refused("--port", "/dev/ttyGIMBALCTL-NONE", "status", words="No such file")
    assert "Errno" not in line and line.count("could not open") == 0


def test_axis_names_of_the_config_work_wherever_an_axis_is_named() -> None:
    port = "sim://names"
    ok("--config", YRP, "--port", port, "jog", "yaw", "10", "--frame", "base")
    joints = json.loads(ok("--config", YRP, "--port", port, "status", "--json"))["joints_deg"]
    assert list(joints) == ["yaw", "roll", "pitch"]
    assert abs(joints["yaw"] - 10) < 0.5 and abs(joints["pitch"]) < 0.5
    ok("--config", YRP, "--port", port, "jog", "pitch", "20", "--frame", "base")
    joints = json.loads(ok("--config", YRP, "--port", port, "status", "--json"))["joints_deg"]
    assert abs(joints["pitch"] - 20) < 0.5
    refused("--config", YRP, "--port", port, "jog", "tilt2", "5",
            words="unknown axis 'tilt2': name one of yaw, roll, pitch (or pan, tilt)")
    region = json.loads(ok("--config", YRP, "analyze", "--json", "--region",
                           "yaw=any, pitch=0..90, roll=0"))["region"]
    assert region["tilt"] == [0.0, 90.0] and region["pan"] == [-180.0, 180.0]
    refused("--config", YRP, "analyze", "--region", "yaw=any, pan=any", words="given twice")
    refused("analyze", "--region", "heading=any", words="--region: region part 'heading=any'")
    # yaw and pitch name pan and tilt on any rig, as the README says
    assert json.loads(ok("analyze", "--json", "--region", "yaw=any, pitch=0..30, roll=0")
                      )["region"]["tilt"] == [0.0, 30.0]


def test_the_readme_analyze_example_for_yaw_roll_pitch_ranks_the_orders() -> None:
    out = ok("--config", YRP, "analyze")
    assert "axis orders for this region, best first:" in out
    assert "1. yaw-roll-pitch (ZXY, yours)" in out


def test_analyze_breaks_ties_on_lock_distance_by_reachability() -> None:
    ranking = json.loads(ok("analyze", "--json"))["ranking"]
    for better, worse in itertools.pairwise(ranking):
        if round(better["min_distance_deg"], 2) == round(worse["min_distance_deg"], 2):
            assert better["reachable_fraction"] >= worse["reachable_fraction"] - 1e-4
    # The rig's own order reaches all of its region and ties on distance with less
    # reachable ones: it comes before every one of them.
    own = next(i for i, s in enumerate(ranking) if s["sequence"] == "ZYX")
    assert ranking[own]["reachable_fraction"] == pytest.approx(1.0)
    tied = [s for s in ranking if round(s["min_distance_deg"], 2) == 0.0]
    assert len(tied) > 5 and tied.index(ranking[own]) == 0


def test_user_config_under_xdg_config_home_comes_after_flag_and_environment(
        tmp_path: Path) -> None:
    home = tmp_path / "xdg-config"  # the suite's XDG_CONFIG_HOME
    (home / "gimbalctl").mkdir(parents=True)
    (home / "gimbalctl" / "config.toml").write_text(Path(YRP).read_text())
    names = json.loads(ok("--port", "sim://xdg", "status", "--json"))["joints_deg"]
    assert list(names) == ["yaw", "roll", "pitch"]
    builtin = str(ROOT / "configs" / "sim-xm430-w350.toml")
    names = json.loads(ok("--config", builtin, "--port", "sim://xdg2", "status",
                          "--json"))["joints_deg"]
    assert list(names) == ["pan", "tilt", "roll"]
    names = json.loads(ok("--port", "sim://xdg2", "status", "--json",
                          env={"GIMBALCTL_CONFIG": builtin}))["joints_deg"]
    assert list(names) == ["pan", "tilt", "roll"]


def test_verbose_logs_retries_and_the_port_on_stderr() -> None:
    done = cli("-v", "--port", "sim://lossy?drop=0.3&seed=3", "status", "--json")
    assert done.returncode == 0, done.stderr
    json.loads(done.stdout)  # the log stays off stdout
    assert "gimbalctl: gimbalctl.bus.base: opened sim://lossy" in done.stderr
    assert "timeouts (try 1 of 3)" in done.stderr
    assert "gimbalctl: gimbalctl.config.rig: config <built-in>" in done.stderr
    quiet = cli("--port", "sim://lossy?drop=0.3&seed=3", "status")
    assert quiet.returncode == 0 and quiet.stderr == ""


def test_status_json_explains_the_per_servo_counts(tmp_path: Path) -> None:
    # A pan range of more than a turn: opening reads the positions in one sync read.
    config = tmp_path / "wide.toml"
    config.write_text((ROOT / "configs" / "sim-xm430-w350.toml").read_text().replace(
        "min_deg = -180.0", "min_deg = -270.0", 1).replace("max_deg = 180.0", "max_deg = 270.0", 1))
    bus = json.loads(ok("--config", str(config), "--port", "sim://counts?state=none",
                        "status", "--json"))["bus"]
    per_servo = sum(c["transactions"] for c in bus["per_servo"].values())
    assert per_servo == bus["total"]["transactions"] + 2  # the sync read counts for each servo
    assert "1 in the total and 1 for each" in bus["counting"]


def test_ctrl_c_while_the_commands_load_exits_130_without_a_traceback(tmp_path: Path) -> None:
    """A real SIGINT, sent by the process to itself at a chosen moment of start-up: while
    the command modules are being imported."""
    hook = tmp_path / "sitecustomize.py"
    hook.write_text(textwrap.dedent("""
        import os, signal, sys

        class Interrupt:
            def find_spec(self, name, path=None, target=None):
                if name == os.environ["INTERRUPT_AT"]:
                    sys.meta_path.remove(self)
                    os.kill(os.getpid(), signal.SIGINT)
                return None

        sys.meta_path.insert(0, Interrupt())
    """))
    # The full command line (status --watch) and the lean path of a plain status.
    for words, module in [*((("status", "--watch"), m) for m in (
            "click", "gimbalctl.cli.app", "gimbalctl.cli.inspect", "gimbalctl.config.rig",
            "gimbalctl.gimbal")), (("status",), "gimbalctl.config.rig"),
            (("status",), "gimbalctl.gimbal")]:
        done = spawn(*words, script=True,
                     env={"PYTHONPATH": str(tmp_path), "INTERRUPT_AT": module})
        assert done.returncode == 130, (module, done.stderr)
        assert "Traceback" not in done.stderr, module
        assert done.stderr.strip().startswith("gimbalctl: interrupted"), done.stderr


def test_an_unexpected_exception_is_exit_1_with_a_bug_report_line(
        monkeypatch: pytest.MonkeyPatch) -> None:
    from gimbalctl.cli.session import Session

    def broken(self: Session) -> None:
        raise RuntimeError("something the code never expected")

    monkeypatch.setattr(Session, "config", broken)
    done = cli("analyze")
    assert done.returncode == 1
    err = done.stderr.strip().splitlines()
    assert err == ["gimbalctl: error: internal error: RuntimeError: something the code never "
                   "expected (a bug in gimbalctl: please report it with the output of the same "
                   "command run with -v)"]


def test_status_watch_json_is_one_object_a_line() -> None:
    proc = subprocess.Popen(command("--port", "sim://watch", "status", "--watch", "--json",
                                    script=True),
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    assert proc.stdout is not None
    lines = [proc.stdout.readline() for _ in range(2)]
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=30)
    assert proc.returncode == 130, err
    for line in lines:
        assert line.endswith("}\n") and "\n" not in line[:-1]
        assert len(json.loads(line)["quaternion"]) == 4


def test_calibrate_rewrites_the_users_file_keeping_its_comments(tmp_path: Path) -> None:
    original = (ROOT / "configs" / "sim-xm430-w350.toml").read_text()
    rig = tmp_path / "my-rig.toml"
    rig.write_text(original)
    ok("--config", str(rig), "--port", "sim://calib", "goto", "--joints", "10,0,0")
    ok("--config", str(rig), "--port", "sim://calib", "calibrate", "--zero-here",
       "--output", str(rig))
    text = rig.read_text()
    comments = [line.strip() for line in original.splitlines() if line.strip().startswith("#")]
    assert comments and all(c in text for c in comments)
    assert text.count("#") == original.count("#")
    assert 'port = "sim://default"' in text  # the file's own port, not the --port given
    pan = json.loads(ok("config", "check", str(rig), "--json"))["axes"][0]
    assert pan["zero_ticks"] != 2048 and abs(pan["zero_ticks"] - 2048 - 114) <= 6
    joints = json.loads(ok("--config", str(rig), "--port", "sim://calib", "status",
                           "--json"))["joints_deg"]
    assert abs(joints["pan"]) < 0.2


def test_every_command_that_prints_takes_json() -> None:
    import click

    from gimbalctl.cli import cli

    def leaves(group: click.Group, path: str) -> list[tuple[str, click.Command]]:
        found = []
        ctx = click.Context(group)
        for name in group.list_commands(ctx):
            command = group.get_command(ctx, name)
            assert command is not None, name
            if isinstance(command, click.Group):
                found += leaves(command, f"{path} {name}")
            else:
                found.append((f"{path} {name}", command))
        return found

    commands = leaves(cli, "gimbalctl")
    assert len(commands) > 20
    # serve prints one line when ready; what it serves is JSON, over its API.
    assert [p for p, c in commands if not any(o.name == "as_json" for o in c.params)] == [
        "gimbalctl serve"]
    for args, key in ((("stop",), "stopped"), (("torque", "on"), "torque")):
        assert key in json.loads(ok("--port", "sim://json", *args, "--json"))


def test_keyframe_numbers_are_bounded(tmp_path: Path) -> None:
    script = tmp_path / "move.toml"
    script.write_text("[[keyframe]]\neuler = [1e300, 0, 0]\n")
    refused("--port", "sim://keys", "run", str(script),
            words="keyframe[0].euler: 1e+300 is outside ±3600")
    script.write_text("[[keyframe]]\neuler = [10, 0, 0]\ntime = 1e12\n")
    refused("--port", "sim://keys", "run", str(script), words="keyframe[0].time: 1e+12 is")


@pytest.mark.parametrize("option", ["delay_ms=inf", "delay_ms=nan", "drop=2"])
def test_bad_sim_options_are_bad_input(option: str) -> None:
    refused("--port", f"sim://opts?{option}", "status", words=f"option {option}")


@pytest.mark.parametrize("config", sorted((ROOT / "configs").glob("*.toml")),
                         ids=lambda p: p.stem)
def test_every_shipped_config_moves_on_sim_by_its_own_axis_names(config: Path) -> None:
    import tomllib

    first = tomllib.loads(config.read_text())["axes"][0]["name"]
    port = f"sim://shipped-{config.stem}"

    def joints() -> dict[str, float]:
        out = ok("--config", str(config), "--port", port, "status", "--json")
        return json.loads(out)["joints_deg"]  # type: ignore[no-any-return]

    before = joints()
    ok("--config", str(config), "--port", port, "jog", first, "5", "--frame", "base")
    after = joints()
    assert next(iter(after)) == first and abs(after[first] - before[first] - 5) < 0.6
