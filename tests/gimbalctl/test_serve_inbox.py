"""The serve's inbox: what waits for the control loop, and in what order.

The newest setpoint replaces one the loop has not taken up (its sender gets the newer
one's outcome), a stop goes first and cancels the moves and setpoints before it, what
comes after a stop is kept, and a full inbox refuses more.  First the inbox itself, then
a controller whose loop is held up by a job until the test lets it go.
"""

from __future__ import annotations

import threading
import time
from concurrent.futures import Future
from typing import Any

import pytest

from gimbalctl import Gimbal, default_config
from gimbalctl.orientation.targets import JointAngles
from gimbalctl.serve.controller import (
    MAX_QUEUED,
    CancelledByStopError,
    Inbox,
    Queued,
    ServeBusyError,
    ServeController,
)

from .serve_rigs import joints_deg, running_controller, still


def job(name: str, kind: str) -> Queued[str]:
    return Queued(name, [Future()], kind)


def drain(inbox: Inbox[str]) -> list[Queued[str]]:
    taken = []
    while (j := inbox.get()) is not None:
        taken.append(j)
    return taken


def test_the_newest_setpoint_replaces_one_not_taken_up_and_keeps_its_sender() -> None:
    inbox: Inbox[str] = Inbox(MAX_QUEUED)
    first, move, second = job("s1", "setpoint"), job("m", "move"), \
        job("s2", "setpoint")
    senders = [*first.futures, *second.futures]
    for j in (first, move, second):
        inbox.put(j)
    taken = drain(inbox)
    # In the order sent, s1 folded into s2 (which came after the move, so it wins).
    assert [j.payload for j in taken] == ["m", "s2"]
    assert taken[1].futures == senders


def test_a_stop_goes_first_and_cancels_the_moves_and_setpoints_before_it() -> None:
    inbox: Inbox[str] = Inbox(MAX_QUEUED)
    move, torque, point = job("m", "move"), job("t", "other"), \
        job("s", "setpoint")
    stop, after = job("stop", "stop"), job("m2", "move")
    for j in (move, torque, point, stop, after):
        inbox.put(j)
    assert [j.payload for j in drain(inbox)] == ["stop", "t", "m2"]
    for cancelled in (move, point):
        with pytest.raises(CancelledByStopError):
            cancelled.futures[0].result(timeout=0)


def test_a_full_inbox_refuses_more_but_a_setpoint_or_a_stop_still_gets_in() -> None:
    inbox: Inbox[str] = Inbox(4)
    for n in range(3):
        inbox.put(job(f"m{n}", "move"))
    inbox.put(job("s", "setpoint"))
    with pytest.raises(ServeBusyError, match="4 commands are waiting"):
        inbox.put(job("m3", "move"))
    inbox.put(job("s2", "setpoint"))  # replaces the queued one: no more room taken
    inbox.put(job("stop", "stop"))  # cancels the rest: always room
    assert [j.payload for j in drain(inbox)] == ["stop"]


def test_setpoints_sent_while_the_loop_is_busy_are_followed_newest_only() -> None:
    """A thousand setpoints while the loop is held up by a job: it follows the last one
    and never runs the others; every sender gets the answer."""
    with running_controller() as ctl:
        release = threading.Event()
        held = ctl.submit(lambda g: release.wait(30))
        followed: list[Future[Any]] = [
            ctl.follow(JointAngles((float(n % 40), 0.0, 0.0), degrees=True), timeout=30.0)
            for n in range(1000)]
        move = ctl.move(lambda g: g.plan(JointAngles((60.0, 0.0, 0.0), degrees=True)))
        stop = ctl.stop()
        release.set()
        held.result(timeout=30)
        stop.result(timeout=30)
        for future in followed:
            with pytest.raises(CancelledByStopError):
                future.result(timeout=30)  # the stop came before the loop took them up
        with pytest.raises(CancelledByStopError):
            move.result(timeout=30)
        assert still(ctl) == pytest.approx((0.0, 0.0, 0.0), abs=0.05)
        # Without a stop: the last of them is what the loop follows.
        release.clear()
        held = ctl.submit(lambda g: release.wait(30))
        followed = [ctl.follow(JointAngles((float(n % 40), 0.0, 0.0), degrees=True),
                               timeout=30.0) for n in range(1000)]
        release.set()
        assert {f.result(timeout=30) for f in followed} == {1}  # the stream after one stop
        assert ctl.commands < 10  # one follow run, not a thousand
        assert still(ctl) == pytest.approx((39.0, 0.0, 0.0), abs=0.6)
        assert joints_deg(ctl)[0] == pytest.approx(39.0, abs=0.6)


def test_a_stream_of_setpoints_faster_than_the_loop_leaves_it_its_cycles() -> None:
    # 300 setpoints that take the loop 2 ms each, one every half millisecond or so: the
    # loop takes the newest between two cycles and keeps cycling (it used to take job
    # after job while any waited: no cycle at all while they came).
    with running_controller(options="timing=none") as controller:
        controller.follow(JointAngles((0.0, 0.0, 0.0)), timeout=30.0).result()  # holding
        before, began = controller.status().loop.cycles, time.monotonic()
        for _ in range(300):
            controller.submit(lambda g: time.sleep(0.002), kind="setpoint")
            time.sleep(0.0005)
        cycles = controller.status().loop.cycles - before
        took = time.monotonic() - began
        assert cycles >= min(5, 10 * took)  # 100 Hz: 15 or more in the 0.15 s it takes


def test_a_serve_started_with_torque_off_leaves_it_off_until_a_command() -> None:
    """Someone who switched torque off to move the camera by hand: starting the serve does
    not stiffen the servos; the first move does."""
    gimbal = Gimbal.open(default_config().with_port("sim://serve-torque-off?state=none"))
    try:
        gimbal.torque(False)
        controller = ServeController(gimbal)
        controller.start()
        try:
            time.sleep(0.1)  # some stretches of the loop
            torque = controller.call(lambda g: [s.torque_on for s in g.bus.telemetry()])
            assert torque == [False, False, False]
            _, number = controller.move(lambda g: g.plan(JointAngles((5, 0, 0),
                                                                     degrees=True))).result()
            controller.wait_move(number, timeout=10)
            torque = controller.call(lambda g: [s.torque_on for s in g.bus.telemetry()])
            assert torque == [True, True, True]
        finally:
            controller.close()
    finally:
        gimbal.close()
