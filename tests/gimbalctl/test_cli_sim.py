"""``gimbalctl sim status|reset`` and sim:// as the config's gimbal, the commands in this
process (each test has its own state directory)."""

from __future__ import annotations

import json
import os
from pathlib import Path

import pytest

from gimbalctl import load_config

from .cli_runner import ok, refused, spawn

CONFIGS = sorted((Path(__file__).resolve().parents[2] / "configs").glob("*.toml"))


def state_file(name: str) -> Path:
    return Path(os.environ["XDG_STATE_HOME"]) / "gimbalctl" / f"sim-{name}.json"


def test_sim_status_and_reset_take_a_name() -> None:
    ok("--port", "sim://named", "goto", "--joints", "20,0,0")
    status = json.loads(ok("sim", "status", "named", "--json"))
    assert status["name"] == "named" and len(status["servos"]) == 3
    before = {s["id"]: s for s in status["servos"]}
    assert all(s["torque"] for s in before.values())
    out = ok("sim", "reset", "named")
    assert out.strip() == "sim://named: servos power-cycled"
    after = json.loads(ok("sim", "status", "named", "--json"))["servos"]
    for servo in after:  # torque off, as after power-up, and each still where it stood
        assert not servo["torque"]
        assert abs(servo["position"] - before[servo["id"]]["position"]) <= 2
    out = ok("sim", "reset", "--forget", "named")
    assert out.strip() == "sim://named: saved state deleted; the next open builds its servos anew"
    assert not state_file("named").exists()
    assert "no saved state" in ok("sim", "status", "named")


@pytest.mark.parametrize("port", ["sim://", "sim://default/x", "sim://-h", "sim://..",
                                  "sim://-"])
def test_a_name_that_is_not_plain_is_refused_and_nothing_is_deleted(port: str) -> None:
    ok("status")  # sim://default now has a saved state
    refused("--port", port, "sim", "reset", words="bad sim bus name")
    refused("sim", "reset", "--", port.removeprefix("sim://"), words="bad sim bus name")
    assert state_file("default").exists()


def test_sim_commands_never_run_a_firmware_sim_from_the_working_directory(
        tmp_path: Path) -> None:
    (tmp_path / "firmware_sim.py").write_text("print('not the simulator')\n")
    (tmp_path / "firmware_sim").mkdir()
    (tmp_path / "firmware_sim" / "__main__.py").write_text("print('not the simulator')\n")
    # A process of its own: its working directory and PYTHONPATH are what is tested.
    done = spawn("sim", "status", cwd=tmp_path, env={"PYTHONPATH": str(tmp_path)})
    assert done.returncode == 0, done.stderr
    assert "not the simulator" not in done.stdout + done.stderr
    assert done.stdout.startswith("sim://default")


@pytest.mark.parametrize("text", [
    "[]", "{}", '{"bus": {}}', '{"saved_at": null, "bus": {}}', '{"saved_at": "x", "bus": {}}',
])
def test_a_corrupt_state_is_one_line_naming_the_file_and_the_fix(text: str) -> None:
    path = state_file("default")
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(text)
    for command in (["status"], ["sim", "status"]):
        refused(*command, words=f"{path}: corrupt sim state")
        refused(*command, words="`gimbalctl sim reset --forget default` starts it anew")
    refused("sim", "reset", words="`gimbalctl sim reset --forget default` starts it anew")
    assert state_file("default").read_text() == text  # a power-cycle needs a state to load
    ok("sim", "reset", "--forget")
    ok("status")


def test_infinite_positions_are_corrupt_too() -> None:
    ok("status")
    path = state_file("default")
    path.write_text(path.read_text().replace('"actual": 2048.0', '"actual": Infinity', 1))
    refused("status", words="expected a finite number in servo state, got inf")


@pytest.mark.parametrize("config", CONFIGS, ids=[c.stem for c in CONFIGS])
def test_every_shipped_config_runs_on_sim(config: Path) -> None:
    out = json.loads(ok("--config", str(config), "--port", f"sim://{config.stem}", "status",
                        "--json"))
    axes = len(load_config(config).axes)  # three, or two on a pan-tilt head
    assert len(out["servos"]) == len(out["joints_deg"]) == axes
    models = {s["model"] for s in json.loads(ok(
        "--port", f"sim://{config.stem}", "sim", "status", "--json"))["servos"]}
    assert models == {line.split('model = "')[1].split('"')[0]
                      for line in config.read_text().splitlines() if 'model = "' in line}


def test_a_saved_bus_of_other_models_is_reported_with_the_fix() -> None:
    configs = {c.stem: c for c in CONFIGS}
    ok("--port", "sim://mixed", "status")  # the built-in XM430 gimbal
    refused("--config", str(configs["sts3215-so100"]), "--port", "sim://mixed", "status",
            words="the saved bus holds 1:XM430-W350,2:XM430-W350,3:XM430-W350, not the "
                  "1:STS3215,2:STS3215,3:STS3215 asked for; `gimbalctl sim reset --forget mixed` "
                  "starts it anew")
