"""The CLI through a running serve: the commands' Gimbal, carried out over its socket.

When a serve holds the port, ``Session.open_gimbal`` gives a ``RemoteGimbal``:
the surface the commands use (``GimbalLike``: plan, goto, play, follow, stop, torque,
status, the joints), each a request to the serve's API over its Unix socket (standard
library http.client only: no ``serve`` extra needed), so every command prints what it
prints without a serve and exits with the same codes.  Commands that need the bus
itself are refused (see ``refuse_bus_commands``).
"""

from __future__ import annotations

import contextlib
import math
import threading
import time
from collections.abc import Callable, Sequence
from concurrent.futures import Future, ThreadPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from gimbalctl.config.rig import GimbalConfig
from gimbalctl.errors import StreamStoppedError
from gimbalctl.gimbal import GimbalLike, GimbalStatus, is_plan
from gimbalctl.mechanism.kinematics import GimbalModel, Joints
from gimbalctl.motion.keyframes import Keyframe, PlayProgress
from gimbalctl.motion.trajectory import JointState, Plan
from gimbalctl.orientation.quaternion import Quaternion
from gimbalctl.orientation.targets import Euler, LookAt, Rate, Setpointable, Target, Turn
from gimbalctl.records import status_from_record
from gimbalctl.serve.client import ServeClient, ServeFaultError
from gimbalctl.serve.locate import RunningServe

_PROGRESS_S = 0.1  # how often a keyframe run's progress is asked for


def joint_tuple(model: GimbalModel, by_name: dict[str, float], free: float = 0.0) -> Joints:
    """The three joint values of the driven joints' by name and, on a pan-tilt head, its
    free roll ``free`` (radians; its roll residual)."""
    values = [by_name[n] for n in model.names]
    if model.two_axis:
        values.append(free)
    a, b, c = values
    return a, b, c


def _radians(by_name: dict[str, float]) -> dict[str, float]:
    """{name: degrees} as {name: radians}."""
    return {k: math.radians(v) for k, v in by_name.items()}


def target_body(target: Setpointable, joints: int) -> dict[str, Any]:
    """A target as the API's goto fields (home, no joint angles: each of the rig's
    ``joints`` at zero)."""
    if isinstance(target, Quaternion):
        return {"quat": list(target.as_wxyz())}
    if isinstance(target, Euler):
        angles = target.angles if target.degrees else tuple(map(math.degrees, target.angles))
        return {"euler": list(angles), **({"order": target.seq} if target.seq else {})}
    if isinstance(target, LookAt):
        return {"look_at": list(target.point)}
    return {"joints": [math.degrees(v) for v in target.radians] or [0.0] * joints}


@dataclass(frozen=True, slots=True)
class RemotePlan:
    """A plan the serve made (a dry run), and the request that carries it out there.

    It is a Plan as the CLI reports plans; the serve streams the move itself, so
    its state here is the goal.
    """

    mode: str
    duration: float
    final: Joints
    peak_rates: Joints
    body: dict[str, Any] = field(default_factory=dict)
    peak_accels: Joints = (0.0, 0.0, 0.0)

    @classmethod
    def from_record(cls, model: GimbalModel, record: dict[str, Any],
                    body: dict[str, Any]) -> RemotePlan:
        """The plan of a goto answer's ``planned`` record (a head's goal with its free roll:
        the roll residual)."""
        free = math.radians(record.get("roll_residual_deg", 0.0))
        return cls(record["path"], record["duration_s"],
                   joint_tuple(model, _radians(record["goal_deg"]), free),
                   joint_tuple(model, _radians(record["peak_rates_dps"])), body)

    def state(self, t: float) -> JointState:
        return JointState(self.final)

    def sample(self, t: float) -> Joints:
        return self.final

    def orientation(self, t: float) -> Quaternion:
        raise NotImplementedError("the serve carries the move out")


class RemoteGimbal:
    """The gimbal a running serve holds, as the CLI commands use it (``GimbalLike``)."""

    def __init__(self, config: GimbalConfig, serve: RunningServe) -> None:
        self.config = config
        self.model = GimbalModel.from_config(config)
        self.client = ServeClient(serve)
        self._joints: Joints = (0.0, 0.0, 0.0)
        self._lapses = 0.0  # when the last setpoint sent lapses (monotonic s)
        self._stream: int | None = None  # the stream its setpoints belong to, once named
        self._setpoint: Quaternion | None = None
        self._recording: _RemoteRecording | None = None  # the serve records for this one
        self._status = self.status()

    def __enter__(self) -> RemoteGimbal:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def close(self) -> None:
        """The serve keeps the bus and the gimbal held: only a recording ends (nothing to
        end if the serve has gone)."""
        if self._recording is not None:
            with contextlib.suppress(ServeFaultError):
                self._recording.stop()

    def status(self) -> GimbalStatus:
        self._status = status_from_record(self.client.request("GET", "/api/status"))
        self._joints = joint_tuple(self.model, self._status.joints, self._status.roll_residual)
        return self._status

    @property
    def joints(self) -> Joints:
        return self._joints

    @property
    def orientation(self) -> Quaternion:
        return self.model.camera(self._joints)

    def _turned(self, turn: Turn) -> Quaternion:
        """Where ``turn`` takes the camera, as the serve works it out (a dry run)."""
        body = {"degrees": math.degrees(turn.angle), "frame": turn.frame, "dry_run": True,
                "axis": turn.axis if isinstance(turn.axis, str) else list(turn.axis)}
        answer = self.client.request("POST", "/api/jog", body)
        return self.model.forward(RemotePlan.from_record(self.model, answer["planned"],
                                                         {}).final)

    @property
    def moving(self) -> bool:
        return any(s.moving for s in self._status.servos)

    def plan(self, target: Target, *, speed: float | None = None,
             duration: float | None = None, path: str | None = None) -> Plan:
        body = target_body(self._turned(target) if isinstance(target, Turn) else target,
                           self.model.driven)
        options = {"speed": None if speed is None else math.degrees(speed),
                   "duration": duration, "path": path}
        body.update({k: v for k, v in options.items() if v is not None})
        answer = self.client.request("POST", "/api/goto", {**body, "dry_run": True})
        return RemotePlan.from_record(self.model, answer["planned"], body)

    def goto(self, target: Target | Plan, *, speed: float | None = None,
             duration: float | None = None, path: str | None = None, wait: bool = True,
             progress: Callable[[float], None] | None = None) -> Plan:
        """The serve carries the move out; meanwhile ``progress`` hears the fraction of its
        planned time gone, as a local move reports it.  ``wait=False``: it is only asked."""
        plan = target if is_plan(target) else self.plan(target, speed=speed,
                                                          duration=duration, path=path)
        if wait:
            self._execute(plan, progress)
        else:
            self.client.request("POST", "/api/goto", _body(plan))
        return plan

    def _execute(self, plan: Plan, progress: Callable[[float], None] | None) -> None:
        began = time.monotonic()

        def tick() -> None:
            assert progress is not None
            progress(min(1.0, (time.monotonic() - began) / max(plan.duration, 1e-9)))

        answer = self._awaited("/api/goto", {**_body(plan), "wait": True},
                               tick if progress is not None else None)
        if progress is not None:
            progress(1.0)  # there
        self._joints = _where(self.model, answer)

    def step(self, seconds: float, interrupt: threading.Event | None = None) -> None:
        """The serve's loop runs on its own: this waits ``seconds`` (or until
        ``interrupt``), then reads where the joints are."""
        if interrupt is None:
            time.sleep(seconds)
        else:
            interrupt.wait(seconds)
        self.status()

    def stop(self) -> None:
        self.client.request("POST", "/api/stop", {})
        self._lapses = 0.0

    def follow(self, target: Setpointable | Rate,
               angular_velocity: Sequence[float] | None = None, frame: str = "base", *,
               timeout: float | None = None) -> bool:
        if isinstance(target, Rate):
            self.client.request("POST", "/api/rate", {
                "rate_dps": [math.degrees(v) for v in target.rate], "frame": target.frame,
                "timeout": target.timeout})
            self._lapses = time.monotonic() + target.timeout
            self._setpoint = None
            return True
        lapse = self.config.control.follow_timeout_s if timeout is None else timeout
        body = {**target_body(target, self.model.driven), "frame": frame, "timeout": lapse}
        if angular_velocity is not None:
            body["rate_dps"] = [math.degrees(v) for v in angular_velocity]
        if self._stream is not None:  # the setpoints this gimbal sends are one stream
            body["stream"] = self._stream
        try:
            self._stream = self.client.request("POST", "/api/follow", body)["stream"]
        except StreamStoppedError:
            self._lapses = 0.0  # a stop ended the stream: nothing is followed any more
            raise
        self._setpoint = (target.quaternion(self.model.sequence.text)
                          if isinstance(target, Euler) else
                          target if isinstance(target, Quaternion) else None)
        self._lapses = time.monotonic() + lapse
        return True

    @property
    def following(self) -> bool:
        return time.monotonic() < self._lapses

    @property
    def tracking_error(self) -> float | None:
        if not self.following or self._setpoint is None:
            return None
        return self.model.miss(self._joints, self._setpoint)

    def torque(self, on: bool) -> None:
        self.client.request("POST", "/api/torque", {"on": on})

    def stabilise(self, on: bool | None = None, yaw: str | None = None) -> str:
        """The serve's stabiliser switched (see ``Gimbal.stabilise``); what it does now."""
        body = {k: v for k, v in (("on", on), ("yaw", yaw)) if v is not None}
        state: str = self.client.request("POST", "/api/stabilise", body)["stabilise"]
        return state

    def play(self, keyframes: Sequence[Keyframe], *, loops: int = 1,
             progress: PlayProgress | None = None) -> Plan:
        """The serve plays the keyframes; meanwhile ``progress`` hears how far it has got
        (``GET /api/run``, a few times a second)."""
        body = {"loops": loops, "keyframes": [
            {"quat": list(k.orientation.as_wxyz()), "time": k.time, "dwell": k.dwell,
             "speed_dps": None if k.speed is None else math.degrees(k.speed)}
            for k in keyframes]}
        def tick() -> None:
            assert progress is not None
            run = self.client.request("GET", "/api/run")
            if run["running"]:
                progress(run["pass"], run["keyframe"], run["fraction"])

        answer = self._awaited("/api/run", body, tick if progress is not None else None)
        self._joints = _where(self.model, answer)
        if progress is not None:
            progress(loops, len(keyframes) - 1, 1.0)
        return RemotePlan.from_record(self.model, answer["planned"], {})

    def _awaited(self, route: str, body: dict[str, Any],
                 tick: Callable[[], None] | None) -> Any:
        """The answer to a ``POST route`` that the serve gives when the motion is over;
        until it comes, ``tick`` every _PROGRESS_S.  Ctrl-C stops the gimbal, which ends the
        motion, so the request returns."""
        with ThreadPoolExecutor(1, thread_name_prefix="gimbalctl-wait") as pool:
            answer: Future[Any] = pool.submit(self.client.request, "POST", route, body,
                                              timeout=None)
            try:
                while True:
                    try:
                        return answer.result(timeout=_PROGRESS_S)
                    except TimeoutError:  # concurrent.futures raises the built-in one
                        if tick is not None:
                            tick()
            except KeyboardInterrupt:
                self.stop()
                raise

    def record(self, path: str | Path) -> _RemoteRecording:
        """The serve writes the telemetry of its loop to ``path`` until the handle's
        ``stop`` (or this gimbal closes)."""
        self.client.request("POST", "/api/record", {"path": str(Path(path).resolve())})
        self._recording = _RemoteRecording(self.client)
        return self._recording


class _RemoteRecording:
    """A recording the serve writes for this gimbal."""

    def __init__(self, client: ServeClient) -> None:
        self._client: ServeClient | None = client

    def stop(self) -> None:
        """Ask the serve to stop it (once)."""
        client, self._client = self._client, None
        if client is not None:
            client.request("POST", "/api/record", {"path": None})


REMOTE_IS_GIMBAL_LIKE: type[GimbalLike] = RemoteGimbal  # (mypy proves it complete)


def _where(model: GimbalModel, answer: dict[str, Any]) -> Joints:
    """The joints where a waited move's answer says it left them."""
    return joint_tuple(model, _radians(answer["joints_deg"]),
                     math.radians(answer.get("roll_residual_deg", 0.0)))


def _body(plan: Plan) -> dict[str, Any]:
    assert isinstance(plan, RemotePlan)
    return plan.body
