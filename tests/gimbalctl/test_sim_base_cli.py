"""``gimbalctl sim base`` end to end: a moving base fed to a running serve, in real time.

The serve runs in a subprocess on its own simulated bus; ``sim base`` posts the attitude
of a banked base for a second, and the serve's status shows the camera held level in the
earth frame meanwhile, rolled against the bank in the base.
"""

from __future__ import annotations

import json
import subprocess
import sys
import time
from collections.abc import Iterator

import pytest

from .test_cli import bad_input, gimbalctl
from .test_mavlink_serve import free_udp_port
from .test_serve_cli import Serve, on, start_serve, status


@pytest.fixture
def rig() -> Iterator[Serve]:
    running = start_serve("sim://simbase?state=none&timing=none")
    yield running
    running.stop()


def test_sim_base_feeds_a_running_serve(rig: Serve) -> None:
    assert_held_level(rig)


def test_sim_base_as_the_autopilot_over_mavlink() -> None:
    udp = free_udp_port()
    running = start_serve("sim://simbasemav?state=none&timing=none", "--mavlink",
                          f"udpin:127.0.0.1:{udp}")
    try:
        assert_held_level(running, "--mavlink", f"udpout:127.0.0.1:{udp}")
    finally:
        running.stop()


def assert_held_level(rig: Serve, *how: str) -> None:
    """``sim base`` (sent ``how``) banks the base 12° for 3 s: meanwhile the serve's status
    says it stabilises, level in the earth frame, rolled against the bank."""
    on(rig, "home")  # holding: the feed alone never switches torque on
    feeding = subprocess.Popen(
        [sys.executable, "-m", "gimbalctl", "--port", rig.port, "sim", "base",
         "--bank", "roll=12", "--wobble", "pitch=3,0.5", "--delay", "0.02", "--duration", "3",
         "--json", *how], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        deadline = time.monotonic() + 30
        while (record := status(rig))["stabilise"] != "on":
            assert time.monotonic() < deadline, record["stabilise"]
            time.sleep(0.1)
        assert record["earth"] is not None
        assert abs(record["earth"]["euler_deg"][2]) < 2.0  # level in the earth frame ...
        assert abs(record["joints_deg"]["roll"] + 12.0) < 2.0  # ... rolled against the bank
    finally:
        out, err = feeding.communicate(timeout=60)
    assert feeding.returncode == 0, err
    fed = json.loads(out)
    assert fed["fed"] > 50 and 2.9 < fed["seconds"] < 4.0, fed


def test_sim_base_refuses_bad_motions_and_a_missing_serve() -> None:
    bad_input("sim", "base", "--wobble", "yaw=3,1", words="give roll=... or pitch=...")
    bad_input("sim", "base", "--wobble", "roll=3", words="give AXIS=DEG,HZ")
    bad_input("sim", "base", "--bank", "roll=120", words="bank: 120 is outside -90..90")
    bad_input("sim", "base", "--feed-hz", "0", words="--feed-hz")
    done = gimbalctl("--port", "sim://nobody?state=none", "sim", "base", "--duration", "1",
                     check=False)
    assert done.returncode == 2
    assert "no serve holds sim://nobody?state=none" in done.stderr
