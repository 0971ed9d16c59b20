"""How the gimbal is driven now, in one place: the execution mode, the servos' torque and
the motion profile each mode needs.

- ``IDLE``: no loop runs; the joints hold (or the loop ran a move the caller waited for).
- ``SERVOS``: the servos run a move of their own (``goto(wait=False)`` with no loop
  running), on their own motion profiles; it survives the process.
- ``STEPPED``: the caller runs the loop (``step``), between its other work.
- ``BACKGROUND``: the loop runs in a thread of its own (``running``).

A move handed over (``goto(wait=False)``) goes to the loop in the last two, to the
servos in the first two.  A move planned while the servos run their own starts from
their measured motion (read from the bus: ``start_state``), else from the commanded.
"""

from __future__ import annotations

import enum
from collections.abc import Sequence

from gimbalctl.bus.joints import JointBus, ServoStatus
from gimbalctl.control.loop import Controller
from gimbalctl.mechanism.kinematics import GimbalModel
from gimbalctl.motion.trajectory import JointState, Plan

STREAM_SPEED_MARGIN = 1.25  # a streaming servo's own velocity cap, over the joint's limit


class Mode(enum.Enum):
    """What drives the joints (see the module)."""

    IDLE = "idle"
    SERVOS = "servos"
    STEPPED = "stepped"
    BACKGROUND = "background"


class ServoSide:
    """The execution mode and the servos' settings for it; every change under the bus lock."""

    def __init__(self, model: GimbalModel, bus: JointBus, control: Controller,
                 servos: Sequence[ServoStatus]) -> None:
        self.model = model
        self.bus = bus
        self.control = control
        self.torque_on = all(servo.torque_on for servo in servos)
        self.mode = (Mode.SERVOS if any(s.velocity_rad_s != 0.0 for s in servos)
                     else Mode.IDLE)
        self._profile: str | None = None  # the profile the servos were last set to

    @property
    def looping(self) -> bool:
        """True when a loop runs on (a move handed over goes to it)."""
        return self.mode in (Mode.STEPPED, Mode.BACKGROUND)

    def engage(self, mode: Mode | None = None) -> None:
        """Torque on, if it is off, and the servos set for streaming: the loop drives them
        (from now on in ``mode``, if given; a background loop keeps its own).

        Under the bus lock, so two threads engaging at once (a streaming command while a
        loop starts) switch torque on once: a second switch would reset the controller and
        drop the setpoint the first thread had just given.
        """
        with self.control.bus_lock:
            if not self.torque_on:
                self.torque(True)
            if self._profile != "stream":
                # A velocity cap a little above the joint limit as a safety net, no
                # servo-side acceleration ramp (the loop shapes it: a second ramp would lag).
                self.bus.set_profile([STREAM_SPEED_MARGIN * j.max_speed
                                      for j in self.model.joints], None)
                self._profile = "stream"
            if self.mode is Mode.SERVOS:
                self.mode = Mode.IDLE  # the loop takes their move over
            if mode is not None and (self.mode is not Mode.BACKGROUND
                                     or mode is Mode.BACKGROUND):
                self.mode = mode

    def enter(self, mode: Mode) -> None:
        """From now on in ``mode`` (torque and the servos' settings as they are)."""
        with self.control.bus_lock:
            self.mode = mode

    def hand_over(self, plan: Plan) -> None:
        """Give ``plan``'s final goal to the servos: their own profiles, set to each joint's
        peak speed and acceleration in it (a slower plan stays slow), carry it out."""
        self.engage()
        joints = self.model.joints
        with self.control.bus_lock:
            # A joint that does not move keeps its limits (0 would mean "unlimited").
            self.bus.set_profile(
                [min(v, j.max_speed) if v > 0 else j.max_speed
                 for v, j in zip(plan.peak_rates, joints, strict=True)],
                [min(a, j.max_accel) if a > 0 else j.max_accel
                 for a, j in zip(plan.peak_accels, joints, strict=True)])
            self._profile = "servo"
            self.bus.write_joints(plan.final)
            self.mode = Mode.SERVOS
        self.control.reset(plan.final)

    def torque(self, on: bool) -> None:
        """Every servo's torque on or off (on: holding where each joint is)."""
        with self.control.bus_lock:
            joints = self.bus.read_joints()
            if on:
                self.bus.write_joints(joints)  # no jump to a stale goal
            self.bus.torque(on)
            self.torque_on = on
            if self.mode is Mode.SERVOS:
                self.mode = Mode.IDLE
        self.control.reset(joints)

    def start_state(self) -> JointState:
        """Where a move planned now starts: the commanded motion, or the servos as
        measured (read from the bus when at rest)."""
        control = self.control
        if control.busy or not control.state.at_rest:
            return control.current()
        with control.bus_lock:
            if self.mode is Mode.SERVOS:  # the servos run a move of their own: its motion
                position, velocity = self.bus.joints_of(self.bus.telemetry())
            else:
                position, velocity = self.bus.read_joints(), (0.0, 0.0, 0.0)
        control.reset(position, velocity)
        return control.state
