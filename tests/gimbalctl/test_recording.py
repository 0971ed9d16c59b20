"""Telemetry recordings: regular files only, written beside the control loop, and a
recording that fails stops itself without stopping the loop."""

from __future__ import annotations

import os
from collections.abc import Iterator
from pathlib import Path

import pytest

from gimbalctl.cli.status_view import status_lines
from gimbalctl.control.telemetry import Recorder, read_recording
from gimbalctl.gimbal import Gimbal
from gimbalctl.orientation.targets import JointAngles
from gimbalctl.records import status_record

from .test_gimbal import open_sim

NAMES = ("pan", "tilt", "roll")


@pytest.fixture
def gimbal() -> Iterator[Gimbal]:
    g, _ = open_sim()
    yield g
    g.close()


def test_only_a_regular_file_is_recorded_to(tmp_path: Path) -> None:
    fifo = tmp_path / "fifo"
    os.mkfifo(fifo)
    with pytest.raises(OSError, match="No such device or address"):
        Recorder(fifo, NAMES)  # nobody reads it: opening it would block
    reader = os.open(fifo, os.O_RDONLY | os.O_NONBLOCK)  # now somebody does: still no file
    try:
        with pytest.raises(OSError, match="not a regular file"):
            Recorder(fifo, NAMES)
    finally:
        os.close(reader)
    with pytest.raises(OSError, match="not a regular file"):
        Recorder("/dev/full", NAMES)
    with pytest.raises(IsADirectoryError):
        Recorder(tmp_path, NAMES)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["fifo"]


def test_a_recording_writes_every_cycle_beside_the_loop(gimbal: Gimbal, tmp_path: Path) -> None:
    recording = gimbal.record(tmp_path / "move.csv")
    assert gimbal.status().recording == str(tmp_path / "move.csv")
    gimbal.goto(JointAngles((30, 0, 0), degrees=True))
    recording.stop()  # what was handed over is written before it closes
    recording = read_recording(tmp_path / "move.csv")
    assert len(recording.columns["t_s"]) > 10
    assert recording.axis("measured", "pan")[-1] == pytest.approx(30.0, abs=0.6)
    assert gimbal.status().recording is None


@pytest.mark.skipif(not os.access("/proc/self/status", os.W_OK),
                    reason="opening /proc/self/status to write needs root")
def test_a_recording_that_fails_stops_itself_and_the_loop_runs_on(gimbal: Gimbal) -> None:
    """/proc/self/status opens as a regular file and then takes no writes (EINVAL)."""
    recording = gimbal.record("/proc/self/status")  # JSON lines: the first write is a row
    gimbal.goto(JointAngles((20, 0, 0), degrees=True))
    gimbal.goto(JointAngles((-20, 0, 0), degrees=True))  # the loop went on
    status = gimbal.status()
    assert status.joints["pan"] == pytest.approx(-0.349, abs=0.01)
    assert status.recording is None
    assert status.recording_error == ("recording to /proc/self/status stopped: "
                                      "Invalid argument")
    record = status_record(status)
    assert record["recording_error"] == status.recording_error
    assert status_lines(record)[-1] == f"recording    {status.recording_error}"
    recording.stop()
    assert gimbal.status().recording_error == status.recording_error  # until the next one
