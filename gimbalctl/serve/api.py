"""The local API: HTTP + JSON and a WebSocket stream, served by aiohttp.

Routes (degrees and the CLI's conventions; see README: serve):

    GET  /api/status        the record of ``status --json``
    POST /api/goto          quat | euler (+order) | joints (one per joint: two on a
                            pan-tilt head) | look_at; speed, duration, path, wait,
                            dry_run -> the plan (the record of ``goto --json``)
    POST /api/jog           axis, degrees, frame, speed, wait, dry_run -> the plan (no
                            roll on a pan-tilt head: an axis vector reports its residual)
    POST /api/home          speed, wait, dry_run -> the plan
    POST /api/follow        a target as for goto: the new setpoint to follow
    POST /api/rate          rate_dps [x, y, z], frame, timeout (the command lapses)
    POST /api/stop          brake to a standstill
    POST /api/torque        on: true | false
    POST /api/base          quat [w, x, y, z] (the base in the earth frame), rate_dps, delay
    POST /api/stabilise     on: true | false, yaw: follow | lock -> what it does, and
                            the axes it holds (roll not available on a pan-tilt head)
    POST /api/record        path (absolute; null stops): telemetry per cycle, socket only
    POST /api/run           keyframes [{quat, time, speed_dps, dwell}], loops -> the plan
    GET  /api/run           the run under way: pass, passes, keyframe, keyframes, fraction
    WS   /api/stream        ?rate_hz=N: status records out; follow/rate/base/stabilise/stop in

Bad input is 400 with ``{"error": ...}`` in the CLI's words and nothing moves;
a bus or servo fault is 409.
"""

from __future__ import annotations

import asyncio
import json
import math
from collections.abc import Awaitable, Callable, Mapping, Sequence
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass
from functools import partial
from pathlib import Path
from typing import Any

from aiohttp import WSMsgType, web

from gimbalctl.errors import BusError, GimbalError, MoveTimeoutError, StreamStoppedError
from gimbalctl.gimbal import Gimbal, GimbalStatus
from gimbalctl.motion.inputs import (
    BASE_KEYS,
    MAX_TEXT_BYTES,
    STABILISE_KEYS,
    TARGETS,
    InputError,
    MoveOptions,
    body_of,
    check_keys,
    loads,
    parse_aim,
    parse_base,
    parse_jog,
    parse_keyframes,
    parse_move,
    parse_rate,
    parse_stabilise,
    parse_stream,
    parse_torque,
    parse_turning,
)
from gimbalctl.motion.keyframes import (
    Keyframe,
    approach_pace,
    arrivals,
    heading_for,
    legs,
    plan_keyframes,
)
from gimbalctl.motion.planning import PathMove, aimed_from
from gimbalctl.motion.trajectory import JointState, Plan
from gimbalctl.orientation.targets import HOME, Absolute, Rate, Target, Turn
from gimbalctl.plain import degrees_by_name
from gimbalctl.records import plan_record, status_record, where_record
from gimbalctl.serve.controller import CancelledByStopError, LoopControl, Pose, ServeBusyError
from gimbalctl.serve.planner import Planner

STATIC = Path(__file__).resolve().parent / "static"
MAX_STREAM_HZ = 50.0
_MOVE_KEYS = ("speed", "duration", "path", "wait", "dry_run")
_FOLLOW_KEYS = (*TARGETS, "order", "rate_dps", "frame", "timeout", "stream")
_RATE_KEYS = ("rate_dps", "frame", "timeout")


@dataclass
class _Playing:
    """How far a keyframe run has got: the pass (0: heading for the start), when its move
    under way began (on the control loop's clock) and how long it takes, and the keyframes'
    arrivals in it (none in an approach, which heads for the first)."""

    passes: int
    keyframes: int
    pass_number: int = 0
    began: float = 0.0
    duration: float = 0.0
    arrivals: tuple[float, ...] = ()

    def begin(self, pass_number: int, began: float, duration: float,
              arrivals: tuple[float, ...]) -> None:
        """A move of the run has begun."""
        self.pass_number, self.began, self.duration = pass_number, began, duration
        self.arrivals = arrivals

    def progress(self, now: float) -> dict[str, Any]:
        """The record of ``GET /api/run`` at time ``now`` (the control loop's clock)."""
        elapsed = max(0.0, now - self.began)
        fraction = min(1.0, elapsed / self.duration) if self.duration > 0 else 1.0
        keyframe = heading_for(self.arrivals, elapsed) if self.arrivals else 0
        return {"running": True, "pass": self.pass_number, "passes": self.passes,
                "keyframe": keyframe, "keyframes": self.keyframes,
                "fraction": round(fraction, 4)}


class InterruptedRunError(GimbalError):
    """A keyframe run was cut short by another command (answered 409)."""


def error_status(exc: BaseException) -> int | None:
    """409 for a fault or a command a stop cancelled, 503 when the loop's inbox is full,
    400 for bad input, None for anything else (a bug: 500)."""
    if isinstance(exc, ServeBusyError):
        return 503
    if isinstance(exc, BusError | MoveTimeoutError | InterruptedRunError | StreamStoppedError
                  | CancelledByStopError):
        return 409
    if isinstance(exc, GimbalError | ValueError):
        return 400
    return None


@web.middleware
async def _errors(request: web.Request,
                  handler: Callable[[web.Request], Awaitable[web.StreamResponse]],
                  ) -> web.StreamResponse:
    try:
        return await handler(request)
    except web.HTTPRequestEntityTooLarge:  # aiohttp's own answer would be text, not JSON
        return web.json_response({"error": f"the request body is larger than "
                                           f"{MAX_TEXT_BYTES // 1024} KiB"}, status=413)
    except Exception as exc:
        status = error_status(exc)
        if status is None:
            raise
        stopped = {"stream_stopped": True} if isinstance(exc, StreamStoppedError) else {}
        return web.json_response({"error": str(exc) or type(exc).__name__, **stopped},
                                 status=status)


async def _no_route(request: web.Request) -> web.Response:
    """Any /api/ request no route takes (the panel's files would answer it otherwise): 404
    in the API's own words for a path it does not have; 405, with the methods it takes,
    for one it has but not with this method."""
    methods = sorted({route.method for route in request.app.router.routes()
                      if route.resource is not None
                      and route.resource.canonical == request.path} - {"HEAD"})
    if methods:
        return web.json_response(
            {"error": f"{request.path} takes {' or '.join(methods)}, not {request.method}"},
            status=405, headers={"Allow": ", ".join(methods)})
    return web.json_response({"error": f"no such route: {request.method} {request.path}"},
                             status=404)


async def _body(request: web.Request, known: tuple[str, ...]) -> Mapping[str, Any]:
    if not request.can_read_body:
        body: Mapping[str, Any] = {}
    else:
        body = body_of(loads(await request.read()))
    check_keys(body, known)
    return body



class Api:
    """The route handlers over one controller."""

    def __init__(self, controller: LoopControl, planner: Planner) -> None:
        self.controller = controller
        self.planner = planner
        self.names = controller.model.names
        self.joints = controller.model.driven  # how many a joint target takes
        self._playing: _Playing | None = None  # the keyframe run under way
        self._status_json: tuple[GimbalStatus | None, str] = (None, "")
        self._stream_json: tuple[GimbalStatus | None, str | None, str] = (None, None, "")

    async def _run_move(self, target: Target, options: MoveOptions,
                        **how: Any) -> web.Response:
        """Plan a move to ``target`` (with ``how``: speed, duration, path) and start it; a
        dry run is planned by the planner's process, from the state the loop gave."""
        ctl = self.controller
        if options.dry_run:
            absolute, start = await asyncio.wrap_future(ctl.submit(partial(_start_of, target)))
            try:
                planned = await asyncio.wrap_future(self.planner.plan_record(start, absolute,
                                                                        **how))
            except BrokenProcessPool:
                raise ServeBusyError("the planner's process ended; the next dry run starts "
                                     "it again") from None
            return web.json_response({"planned": planned, "waited": False})
        plan, number = await asyncio.wrap_future(ctl.move(partial(Gimbal.plan, target=target,
                                                                  **how)))
        record: dict[str, Any] = {"planned": plan_record(self.names, plan),
                                  "waited": options.wait}
        if record["waited"]:
            await asyncio.get_running_loop().run_in_executor(None, ctl.wait_move, number)
            record.update(where_record(ctl.model, ctl.pose.joints))
        return web.json_response(record)

    async def status(self, request: web.Request) -> web.Response:
        """The status, or 409 with the error a status without a serve would fail with
        (the servos could not be read: one is lost, say)."""
        if (error := self.controller.status_error) is not None:
            raise error
        return web.Response(text=self._status_text(), content_type="application/json")

    async def goto(self, request: web.Request) -> web.Response:
        body = await _body(request, (*TARGETS, "order", *_MOVE_KEYS))
        aim, options = parse_aim(body, self.joints), parse_move(body)
        return await self._run_move(aim.setpoint, options, speed=options.speed,
                                    duration=options.duration, path=options.path)

    async def jog(self, request: web.Request) -> web.Response:
        body = await _body(request, ("axis", "degrees", "frame", "speed", "wait", "dry_run"))
        angle, axis, frame = parse_jog(body, self.names)
        options = parse_move(body)
        return await self._run_move(Turn(angle, axis, frame), options,
                                    speed=options.speed)

    async def home(self, request: web.Request) -> web.Response:
        body = await _body(request, ("speed", "wait", "dry_run"))
        options = parse_move(body)
        return await self._run_move(HOME, options,
                                    speed=options.speed)

    async def follow(self, request: web.Request) -> web.Response:
        return web.json_response(await self._follow(await _body(request, _FOLLOW_KEYS)))

    async def _follow(self, body: Mapping[str, Any]) -> dict[str, Any]:
        check_keys(body, _FOLLOW_KEYS)
        target = parse_aim(body, self.joints).setpoint
        spin, frame, timeout = parse_turning(body)
        stream = parse_stream(body)
        stops = await asyncio.wrap_future(self.controller.follow(target, spin, frame or "base",
                                                                 timeout, stream))
        return {"following": True, "stream": stops}

    async def rate(self, request: web.Request) -> web.Response:
        return web.json_response(await self._rate(await _body(request, _RATE_KEYS)))

    async def _rate(self, body: Mapping[str, Any]) -> dict[str, Any]:
        check_keys(body, _RATE_KEYS)
        rates, frame, timeout = parse_rate(body)
        await asyncio.wrap_future(self.controller.command(
            partial(Gimbal.follow, target=Rate(rates, frame, timeout)), kind="setpoint"))
        return {"rate_dps": [round(math.degrees(v), 4) for v in rates], "frame": frame,
                "lapses_in_s": timeout}

    async def base(self, request: web.Request) -> web.Response:
        return web.json_response(await self._base(await _body(request, BASE_KEYS)))

    async def _base(self, body: Mapping[str, Any]) -> dict[str, Any]:
        """A sample of the base's attitude, stamped at its arrival less its ``delay``."""
        attitude, rate, delay = parse_base(body)
        ctl = self.controller
        taken = await asyncio.wrap_future(ctl.base(attitude, rate, ctl.clock.monotonic() - delay))
        return {"taken": taken}

    async def stabilise(self, request: web.Request) -> web.Response:
        return web.json_response(await self._stabilise(await _body(request, STABILISE_KEYS)))

    async def _stabilise(self, body: Mapping[str, Any]) -> dict[str, Any]:
        on, yaw = parse_stabilise(body)
        return await asyncio.wrap_future(self.controller.stabilise(on, yaw))

    async def stop(self, request: web.Request) -> web.Response:
        await _body(request, ())
        return web.json_response(await self._stop())

    async def _stop(self) -> dict[str, Any]:
        await asyncio.wrap_future(self.controller.stop())
        return {"stopped": True}

    async def run(self, request: web.Request) -> web.Response:
        """Play keyframes: to the first, then the spline through them, ``loops`` times.

        Each leg is a move of its own; a command from another client in between
        (a stop, say) ends the run there, answered 409.  ``GET /api/run`` says how far
        it has got meanwhile."""
        keyframes, loops = parse_keyframes(await _body(request, ("keyframes", "loops")))
        ctl = self.controller
        before = ctl.commands
        hold = math.radians(ctl.config.control.singular_tolerance_deg)
        duration, speed = approach_pace(ctl.model, keyframes[0])
        approach = partial(Gimbal.plan, target=keyframes[0].orientation, duration=duration,
                           speed=speed)

        # The whole run is planned before anything moves: the approach in the loop (one
        # joint move), the pass through the keyframes beside it (it takes a while).
        first, _ = await asyncio.wrap_future(ctl.move(approach, dry_run=True))
        planned = await asyncio.get_running_loop().run_in_executor(
            None, plan_keyframes, ctl.model, first.final, keyframes, hold)
        if ctl.commands != before:
            raise InterruptedRunError("the run was interrupted by another command while it "
                                      "was planned")

        the_pass = partial(_the_pass, planned, keyframes, hold)
        playing = _Playing(loops, len(keyframes))
        spline: Plan = planned
        try:
            for leg in legs(keyframes, loops):
                if leg.through:
                    spline = await self._leg(playing, leg.pass_number, the_pass, keyframes)
                else:
                    await self._leg(playing, leg.pass_number, approach)
        finally:
            if self._playing is playing:
                self._playing = None
        return web.json_response({"planned": plan_record(self.names, spline), "waited": True,
                                  **where_record(ctl.model, ctl.pose.joints)})

    async def _leg(self, playing: _Playing, pass_number: int,
                   plan_of: Callable[[Gimbal], Plan],
                   keyframes: Sequence[Keyframe] = ()) -> Plan:
        """One move of a run, waited for; ``keyframes``: those it flies through."""
        ctl = self.controller
        plan, number = await asyncio.wrap_future(ctl.move(plan_of))
        mine = ctl.commands
        if plan.duration > 0 or pass_number > 0:  # an approach to where the camera is: none
            playing.begin(pass_number, ctl.clock.monotonic(), plan.duration,
                          arrivals(plan, keyframes) if isinstance(plan, PathMove) else ())
            self._playing = playing  # running, as GET /api/run says, from its first move
        await asyncio.get_running_loop().run_in_executor(None, ctl.wait_move, number)
        if ctl.commands != mine:
            raise InterruptedRunError("the run was interrupted by another command")
        return plan

    async def run_progress(self, request: web.Request) -> web.Response:
        """How far the keyframe run under way has got; ``{"running": false}`` if none."""
        playing = self._playing
        return web.json_response({"running": False} if playing is None
                                 else playing.progress(self.controller.clock.monotonic()))

    async def recording(self, request: web.Request) -> web.Response:
        """Write a row of telemetry per control cycle to ``path`` (absolute: the serve's
        file, as ``--record`` writes it), or stop with ``path`` null.  Only over the
        serve's own socket (yours alone): a loopback port is open to other users."""
        if not isinstance(request.transport and request.transport.get_extra_info("sockname"),
                          str):
            raise InputError("record", "only over the serve's own socket, not over HTTP")
        path = (await _body(request, ("path",))).get("path")
        if path is not None and not (isinstance(path, str) and Path(path).is_absolute()):
            raise InputError("path", f"must be an absolute file path, got {path!r}")
        await asyncio.wrap_future(self.controller.record(path))
        return web.json_response({"recording": path})

    async def torque(self, request: web.Request) -> web.Response:
        on = parse_torque(await _body(request, ("on",)))
        await asyncio.wrap_future(self.controller.command(partial(Gimbal.torque, on=on),
                                                          holds=on))
        return web.json_response({"torque": "on" if on else "off"})

    async def stream(self, request: web.Request) -> web.WebSocketResponse:
        try:
            rate = float(request.query.get("rate_hz", "10"))
        except ValueError:
            rate = math.nan
        if not 0 < rate <= MAX_STREAM_HZ:
            raise InputError("rate_hz", f"must be above 0 and at most {MAX_STREAM_HZ:g}, "
                                        f"got {request.query.get('rate_hz')!r}")
        ws = web.WebSocketResponse(heartbeat=10.0, max_msg_size=MAX_TEXT_BYTES)
        await ws.prepare(request)
        sender = asyncio.create_task(self._send_status(ws, 1.0 / rate))
        try:
            async for message in ws:
                if message.type == WSMsgType.TEXT:
                    await ws.send_json(await self._stream_command(message.data))
                elif message.type == WSMsgType.BINARY:  # refused, as bad text is: not unheard
                    await ws.send_json({"type": "error", "error": "the stream takes JSON text "
                                                                  "messages, not binary ones"})
        finally:
            sender.cancel()
        return ws

    async def _send_status(self, ws: web.WebSocketResponse, period: float) -> None:
        """The loop's latest snapshot every ``period`` s of the event loop's (wall) time,
        whatever clock the loop keeps: on a fixed schedule, so the rate is the one asked
        for; one that comes late is sent at once and the schedule goes on from it."""
        clock = asyncio.get_running_loop()
        due = clock.time()
        while not ws.closed:
            try:
                await ws.send_str(self._stream_text())
            except ConnectionError:  # the client went away mid-stream
                return
            due = max(due + period, clock.time())
            await asyncio.sleep(due - clock.time())

    def _status_text(self) -> str:
        """GET /api/status's body: encoded once per status snapshot, however many ask."""
        status = self.controller.status()
        if self._status_json[0] is not status:
            self._status_json = (status, json.dumps(status_record(status)))
        return self._status_json[1]

    def _stream_text(self) -> str:
        """A status message of the stream: encoded once per snapshot, as the status is."""
        ctl = self.controller
        status, fault = ctl.status(), ctl.fault
        if self._stream_json[0] is not status or self._stream_json[1] != fault:
            pose = ctl.pose
            self._stream_json = (status, fault, json.dumps({
                "type": "status", "status": status_record(status), **self._goals(pose),
                "moving": pose.moving, "fault": fault}))
        return self._stream_json[2]

    def _goals(self, pose: Pose) -> dict[str, Any]:
        """The goals last written and how far the camera is from where they point (on a
        head, its optical axis from theirs: ``GimbalModel.miss``, as ``--record`` says)."""
        model = self.controller.model
        error = model.miss(pose.joints, model.forward(pose.goals))
        return {"goal_deg": degrees_by_name(model.names, pose.goals),
                "orientation_error_deg": round(math.degrees(error), 4)}

    async def _stream_command(self, text: str) -> dict[str, Any]:
        """One setpoint from the stream; the answer (or the error) goes back on it."""
        try:
            body = dict(body_of(loads(text)))
            kind = body.pop("type", None)
            if kind == "follow":
                return {"type": "follow", **await self._follow(body)}
            if kind == "rate":
                return {"type": "rate", **await self._rate(body)}
            if kind == "base":
                return {"type": "base", **await self._base(body)}
            if kind == "stabilise":
                return {"type": "stabilise", **await self._stabilise(body)}
            if kind == "stop":
                check_keys(body, ())
                return {"type": "stop", **await self._stop()}
            raise InputError("type", f"{kind!r} is not follow, rate, base, stabilise or stop")
        except Exception as exc:
            if error_status(exc) is None:
                raise
            return {"type": "error", "error": str(exc)}


def _start_of(target: Target, gimbal: Gimbal) -> tuple[Absolute, JointState]:
    """Where a move to ``target`` would start from, and the target from there (a dry run's
    inputs, for the planner's process): as the move's, a point to look at pointed to by
    a head with no roll residual."""
    start = gimbal.start_state()
    return aimed_from(gimbal.model, target, start.position), start


def _the_pass(planned: Plan, keyframes: Sequence[Keyframe], hold: float,
              gimbal: Gimbal) -> Plan:
    """A keyframe run's pass: the one ``planned`` when the approach ended where it was
    planned to, else one planned from where it did end."""
    start = planned.sample(0.0)
    position = gimbal.commanded.position
    if max(abs(a - b) for a, b in zip(position, start, strict=True)) < 1e-9:
        return planned
    return plan_keyframes(gimbal.model, position, keyframes, hold)


async def _index(request: web.Request) -> web.StreamResponse:
    index = STATIC / "index.html"
    if not index.is_file():
        raise web.HTTPNotFound(text="the browser panel is not installed\n")
    return web.FileResponse(index)


PLANNER = web.AppKey("planner", Planner)  # the app's planner, for the serve to start early


def make_app(controller: LoopControl) -> web.Application:
    """The aiohttp application for ``controller``: the API, and the panel's files at /."""
    planner = Planner(controller.config)
    api = Api(controller, planner)
    app = web.Application(middlewares=[_errors], client_max_size=MAX_TEXT_BYTES)
    app[PLANNER] = planner

    async def close_planner(app: web.Application) -> None:
        await asyncio.get_running_loop().run_in_executor(None, planner.close)
    app.on_cleanup.append(close_planner)
    app.add_routes([
        web.get("/api/status", api.status),
        web.post("/api/goto", api.goto),
        web.post("/api/jog", api.jog),
        web.post("/api/home", api.home),
        web.post("/api/follow", api.follow),
        web.post("/api/rate", api.rate),
        web.post("/api/stop", api.stop),
        web.post("/api/torque", api.torque),
        web.post("/api/base", api.base),
        web.post("/api/stabilise", api.stabilise),
        web.post("/api/record", api.recording),
        web.post("/api/run", api.run),
        web.get("/api/run", api.run_progress),
        web.get("/api/stream", api.stream),
        web.route("*", "/api/{rest:.*}", _no_route),
        web.get("/", _index),
    ])
    if STATIC.is_dir():
        app.router.add_static("/", STATIC)
    return app
