"""The control loop works out each cycle's goals while its positions are on the wire, and
uses them only while nothing has changed: a command or a late write gets goals worked out
anew."""

from __future__ import annotations

from collections.abc import Iterator

import pytest

from firmware_sim import state
from gimbalctl import JointAngles
from gimbalctl.control.loop import Controller
from gimbalctl.gimbal import Gimbal

from .test_gimbal import open_sim


@pytest.fixture
def gimbal() -> Iterator[Gimbal]:
    g, name = open_sim()
    g.sim_name = name  # type: ignore[attr-defined]
    try:
        yield g
    finally:
        g.close()


def goals_on_the_servos(g: Gimbal) -> list[int]:
    """The Goal Position each simulated servo holds."""
    bus = state.open_link(g.sim_name).bus  # type: ignore[attr-defined]
    return [bus.servo(n).read_item("Goal_Position") for n in (1, 2, 3)]  # type: ignore[union-attr]


def moving(g: Gimbal, cycles: int) -> Controller:
    """The controller, ``cycles`` cycles into a long pan move, on the manual clock, when
    the next cycle is due."""
    control = g._drive.control
    g.step(0.0)  # torque on
    g.goto(JointAngles((170, 0, 0), degrees=True), wait=False)  # the move begun
    for _ in range(cycles):
        control.cycle()
        g.clock.sleep(control.period)
    return control


def counting_next(control: Controller) -> list[float]:
    """Record the times the controller works goals out for."""
    times: list[float] = []
    inner = control._next

    def counted(now: float):  # type: ignore[no-untyped-def]
        times.append(now)
        return inner(now)
    control._next = counted  # type: ignore[method-assign]
    return times


def test_each_goal_is_worked_out_once_while_cycles_run_alike(gimbal: Gimbal) -> None:
    control = moving(gimbal, 3)
    times = counting_next(control)
    conversions = control.bus._conversions
    for _ in range(20):
        control.cycle()
        gimbal.clock.sleep(control.period)
        # What went out is what the loop commanded, for the time it says it wrote it.
        assert goals_on_the_servos(gimbal) == [c.ticks(p) for c, p in
                                               zip(conversions, control.state.position,
                                                   strict=True)]
    assert len(times) == 20  # once a cycle, ahead of its write: none worked out again


def test_a_command_after_the_work_ahead_is_obeyed_at_the_next_write(gimbal: Gimbal) -> None:
    control = moving(gimbal, 5)  # still speeding up
    speed = control.state.velocity[0]
    control.brake()  # between cycles: the goals worked out ahead are for the move
    control.cycle()
    assert 0.0 < control.state.velocity[0] < speed  # braking, not the move speeding on


def test_goals_worked_out_ahead_move_on_with_the_plan(gimbal: Gimbal) -> None:
    control = moving(gimbal, 5)
    speed = control.state.velocity[0]
    control.cycle()
    assert control.state.velocity[0] > speed  # the control of the test above: it speeds on


def test_a_late_write_gets_its_goals_worked_out_at_its_time(gimbal: Gimbal) -> None:
    control = moving(gimbal, 5)
    times = counting_next(control)
    read = control.bus.read_joints

    def slow_read(**options):  # type: ignore[no-untyped-def]
        positions = read(**options)
        gimbal.clock.sleep(control.period)  # the reply took a cycle longer than before
        return positions
    control.bus.read_joints = slow_read  # type: ignore[method-assign]
    control.cycle()
    written = gimbal.clock.monotonic()  # (the write itself takes no time on this clock)
    # Worked out ahead for the usual time, then again for when the write came.
    assert len(times) == 2 and times[-1] == written == control._last_write
