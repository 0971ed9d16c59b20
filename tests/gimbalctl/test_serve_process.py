"""The serve's control loop in a process of its own: commands, answers and errors cross the
pipe as they are; a stream of setpoints reaches the loop one at a time, newest last; a
stop still overtakes; and whichever process dies, the other ends in a controlled way."""

from __future__ import annotations

import itertools
import os
import pickle
import re
import signal
import subprocess
import sys
import time
from collections.abc import Iterator
from concurrent.futures import Future
from functools import partial
from pathlib import Path

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from gimbalctl import default_config
from gimbalctl.errors import GimbalError, UnreachableError
from gimbalctl.gimbal import Gimbal
from gimbalctl.mechanism.kinematics import GimbalModel
from gimbalctl.motion.inputs import InputError
from gimbalctl.motion.trajectory import JointState, braking, joint_move
from gimbalctl.orientation.euler import EulerSequence
from gimbalctl.orientation.targets import JointAngles
from gimbalctl.serve.controller import CancelledByStopError
from gimbalctl.serve.loop_process import LoopLostError, LoopProcess

from .test_serve_cli import Serve, on, start_serve

_names = itertools.count()
SEQUENCES = [a + b + c for a in "xyz" for b in "xyz" for c in "xyz" if a != b != c]


@pytest.fixture
def loop() -> Iterator[LoopProcess]:
    config = default_config().with_port(f"sim://proc{next(_names)}?state=none&timing=none")
    with LoopProcess(config) as running:
        yield running


def settle(loop: LoopProcess, joints: tuple[float, float, float], within: float = 5.0) -> None:
    deadline = time.monotonic() + within
    while time.monotonic() < deadline:
        if max(abs(a - b) for a, b in zip(loop.pose.joints, joints, strict=True)) < 0.01:
            return
        time.sleep(0.02)
    pytest.fail(f"the joints stayed at {loop.pose.joints}, not {joints}")


def test_commands_cross_to_the_loop_and_their_answers_and_errors_come_back(
        loop: LoopProcess) -> None:
    assert loop.follow(JointAngles((0.2, 0.3, 0.0))).result(10) == 0
    settle(loop, (0.2, 0.3, 0.0))
    assert loop.status().joints["tilt"] == pytest.approx(0.3, abs=0.01)
    plan, number = loop.move(partial(Gimbal.plan, target=JointAngles((-0.4, 0.0, 0.1)))).result(10)
    assert number == 1 and plan.final == pytest.approx((-0.4, 0.0, 0.1))
    assert plan.duration > 0.1  # the plan itself, sampled where it was made
    loop.wait_move(number, timeout=10)
    assert loop.pose.joints == pytest.approx((-0.4, 0.0, 0.1), abs=0.01)
    # Errors keep their kind and their fields.
    with pytest.raises(UnreachableError) as unreachable:
        loop.follow(JointAngles((0.0, 3.0, 0.0))).result(10)
    assert unreachable.value.axis == "tilt"
    with pytest.raises(InputError) as refused:
        loop.record("/dev/full").result(10)
    assert refused.value.field == "path" and "not a regular file" in refused.value.reason
    assert loop.pose.joints == pytest.approx((-0.4, 0.0, 0.1), abs=0.01)  # nothing moved


def test_a_command_that_does_not_pickle_is_refused_and_the_loop_goes_on(
        loop: LoopProcess) -> None:
    with pytest.raises(TypeError, match="must pickle"):
        loop.submit(lambda g: g.stop()).result(10)
    assert loop.follow(JointAngles((0.1, 0.0, 0.0))).result(10) == 0
    settle(loop, (0.1, 0.0, 0.0))


def test_a_stream_reaches_the_loop_one_setpoint_at_a_time_and_ends_at_the_newest(
        loop: LoopProcess) -> None:
    before = loop.commands
    futures = [loop.follow(JointAngles((0.5 * k / 1999, 0.0, 0.0))) for k in range(2000)]
    for future in futures:
        assert future.result(20) == 0  # each answered: by its own outcome or a newer one's
    settle(loop, (0.5, 0.0, 0.0))
    carried_out = loop.commands - before
    assert 1 <= carried_out < 1000  # sent as fast as a thread can: most were superseded


def test_a_stop_overtakes_the_setpoints_waiting_and_nothing_moves_after_it(
        loop: LoopProcess) -> None:
    """500 setpoints sent as fast as a thread can, then a stop: the one waiting (if the
    loop has not taken the newest already: a race, so up to five tries) is cancelled, and
    the joints hold short of the last."""
    for _ in range(5):
        start = loop.pose.joints[0]
        futures: list[Future[int]] = [loop.follow(JointAngles((start + 0.001 * k, 0.0, 0.0)))
                                      for k in range(500)]
        loop.stop().result(10)
        outcomes = []
        for future in futures:
            try:
                outcomes.append(future.result(10))
            except CancelledByStopError:
                outcomes.append(None)
        assert set(outcomes) <= {0, None}
        if None in outcomes:  # some never reached the loop
            break
    else:
        pytest.fail("in five tries no setpoint was left waiting for the stop to overtake")
    time.sleep(0.1)  # the pose the loop publishes next
    held = loop.pose.joints
    time.sleep(0.5)
    assert loop.pose.joints == pytest.approx(held, abs=0.002)  # within an encoder tick
    assert held[0] < start + 0.001 * 499 - 0.05  # well short of the last setpoint


@settings(max_examples=30, deadline=None)
@given(st.sampled_from(SEQUENCES + [s.upper() for s in SEQUENCES]),
       st.tuples(*[st.floats(-1.5, 1.5)] * 3), st.tuples(*[st.floats(-2.0, 2.0)] * 3))
def test_moves_models_and_sequences_pickle_as_themselves(
        sequence: str, goal: tuple[float, float, float],
        velocity: tuple[float, float, float]) -> None:
    assert pickle.loads(pickle.dumps(EulerSequence.parse(sequence))) == \
        EulerSequence.parse(sequence)
    model = GimbalModel.from_config(default_config())
    copy = pickle.loads(pickle.dumps(model))
    assert copy.joints == model.joints and copy.sequence == model.sequence
    start = JointState((0.0, 0.1, -0.2), velocity)
    for move in (joint_move(model, start, goal), braking(model, start)):
        again = pickle.loads(pickle.dumps(move))
        assert again.duration == move.duration and again.final == move.final
        for t in (0.0, move.duration / 3, move.duration * 0.9):
            assert again.state(t) == move.state(t)


def test_a_failure_to_open_the_gimbal_comes_back_as_it_is() -> None:
    config = default_config().with_port("/dev/ttyUSB-none-such")
    with pytest.raises(GimbalError, match="ttyUSB-none-such"):
        LoopProcess(config).start()


def test_when_the_loop_process_dies_what_waits_fails_and_the_serve_is_told(
        loop: LoopProcess) -> None:
    told: list[bool] = []
    loop.on_lost = lambda: told.append(True)
    assert loop.pid is not None
    os.kill(loop.pid, signal.SIGKILL)
    deadline = time.monotonic() + 10
    while not told and time.monotonic() < deadline:
        time.sleep(0.02)
    assert told
    with pytest.raises(LoopLostError):
        loop.follow(JointAngles((0.1, 0.0, 0.0))).result(10)
    assert loop.fault == "the control loop's process ended"


# -- the serve as a user runs it --------------------------------------------------------

def loop_pid(serve: Serve) -> int:
    found = re.search(r"\(pid (\d+), its control loop pid (\d+)\)", serve.ready)
    assert found, serve.ready
    assert int(found[1]) == serve.process.pid
    return int(found[2])


def gone(pid: int, within: float = 15.0) -> bool:
    deadline = time.monotonic() + within
    while time.monotonic() < deadline:
        try:
            os.kill(pid, 0)
        except ProcessLookupError:
            return True
        time.sleep(0.05)
    return False


def pan(serve: Serve) -> float:
    import json

    return float(json.loads(on(serve, "status", "--json").stdout)["joints_deg"]["pan"])


def test_a_killed_serve_leaves_its_loop_to_brake_and_end(runtime_dir: Path) -> None:
    port = f"sim://orphan{next(_names)}?timing=none"
    serve = start_serve(port)
    child = loop_pid(serve)
    on(serve, "goto", "--joints", "170,0,0", "--speed", "20", "--no-wait")  # 8.5 s
    time.sleep(0.8)
    serve.process.kill()
    serve.process.communicate(timeout=30)
    assert gone(child)  # no orphan loop holding the bus
    # Braked where it was, well short of the goal: a new serve finds it there, still.
    again = start_serve(port)
    try:
        first = pan(again)
        time.sleep(0.3)
        assert 5.0 < first < 120.0
        assert pan(again) == pytest.approx(first, abs=0.1)
    finally:
        again.stop()


def test_a_dead_loop_process_ends_the_serve_with_a_fault(runtime_dir: Path) -> None:
    serve = start_serve(f"sim://lost{next(_names)}?timing=none")
    os.kill(loop_pid(serve), signal.SIGKILL)
    _, err = serve.process.communicate(timeout=60)  # nothing asked: it ends by itself
    assert serve.process.returncode == 3
    assert "control loop's process died" in err.strip().splitlines()[-1]
    assert not list((runtime_dir / "gimbalctl").glob("*.sock"))  # its socket removed


def test_ctrl_c_reaches_both_processes_and_the_loop_still_brakes(runtime_dir: Path) -> None:
    port = f"sim://group{next(_names)}?timing=none"
    process = subprocess.Popen([sys.executable, "-m", "gimbalctl", "--port", port, "serve"],
                               stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                               start_new_session=True)  # its own group, as a terminal's job
    assert process.stdout is not None
    serve = Serve(process, port, process.stdout.readline())
    child = loop_pid(serve)
    on(serve, "goto", "--joints", "170,0,0", "--speed", "20", "--no-wait")
    time.sleep(0.8)
    os.killpg(process.pid, signal.SIGINT)  # what Ctrl-C does: the whole group
    _, err = process.communicate(timeout=60)
    assert process.returncode == 130
    assert err.strip().endswith("the gimbal was stopped")
    assert gone(child)
    again = start_serve(port)
    try:
        first = pan(again)
        assert 5.0 < first < 120.0
        time.sleep(0.3)
        assert pan(again) == pytest.approx(first, abs=0.1)
    finally:
        again.stop()
