"""Seeded fuzzing of every way input reaches gimbalctl: the serve's HTTP API (and its TCP
guard) and WebSocket, its MAVLink endpoint, and the config loader.

The other tests pin the words of each refusal, one case at a time; this one throws many
malformed inputs at each entry point, mutated from valid ones (NaN and ±Infinity, huge
and negative numbers, integers past any float, wrong types, missing and unknown fields,
deep nesting, bytes that are no JSON or TOML at all), and checks the contract they all
share: a refusal in the project's words (400 and an ``error`` naming the problem, an
error message on a WebSocket that stays open, a DENIED/UNSUPPORTED/FAILED COMMAND_ACK
from a MAVLink endpoint that keeps its heartbeat, a one-line ConfigError and exit
status 2), never a 500, a traceback or silence, nothing moved by input refused, and
the joints within their limits whatever MAVLink asks.

Each entry point gets a sweep (every field of a valid input, one at a time, set to each
kind of wrong value) and then random edits of one or two fields at once.  Hypothesis runs
derandomized (the same examples on every run, so the same verdict), each entry point
against one controller on stepped simulated time (see serve_rigs), so that the whole
module takes some ten seconds, twice that on a busy machine.
"""

from __future__ import annotations

import asyncio
import contextlib
import copy
import datetime
import json
import math
import re
from collections import Counter
from collections.abc import Awaitable, Iterator, Sequence
from contextlib import contextmanager
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any, TypeVar

import pytest
from aiohttp import ClientResponse, ClientWebSocketResponse, WSMsgType
from aiohttp.test_utils import TestClient, TestServer
from hypothesis import HealthCheck, Phase, given, settings
from hypothesis import strategies as st

from firmware_sim import state
from gimbalctl import default_config
from gimbalctl.config.rig import load_config, parse_config
from gimbalctl.errors import ConfigError
from gimbalctl.serve import frames
from gimbalctl.serve.api import make_app
from gimbalctl.serve.controller import ServeController
from gimbalctl.serve.mavlink import ML
from gimbalctl.serve.security import Access, protect

from .cli_runner import cli
from .serve_rigs import bus_name, gated, pass_time, running_controller
from .test_mavlink_serve import GIMBAL, Peer, mavlink_rig

T = TypeVar("T")
Client = TestClient[Any, Any]
Key = str | int
Hints = frozenset[str]

NAN, INF = math.nan, math.inf
HUGE_INT = 10**400  # past any float: float(HUGE_INT) overflows
MANY_DIGITS = "<a number of 5000 digits>"  # written out as its digits (json can't: 4300)
DEEP: list[Any] = [0]
for _ in range(40):
    DEEP = [DEEP]  # deeper than inputs.MAX_JSON_DEPTH
BAD_VALUES: tuple[object, ...] = (
    NAN, INF, -INF, 1e308, -1e308, HUGE_INT, -HUGE_INT, MANY_DIGITS, -1, -1e6, 0, 4000,
    1e7, 1e-300, "5", "NaN", "", True, False, None, [], {}, [1, 2, 3], {"x": 1}, DEEP)
UNKNOWN_KEYS = ("sped", "Euler", "", "x y", "é", "__proto__")
EDITS = ("replace",) * 4 + ("nudge",) * 2 + ("delete", "unknown", "grow")
"""The ways to change a valid input: most break it, a nudge (a number halved, or its sign
turned) mostly keeps it valid, so that inputs obeyed are fuzzed too."""
ACK_S = ANSWER_S = 10.0  # wall seconds an answer may take on a busy machine (none: a bug)
FUZZ = settings(max_examples=60, derandomize=True, database=None, deadline=None,
                suppress_health_check=[HealthCheck.too_slow])
STATEFUL = settings(FUZZ, phases=[Phase.explicit, Phase.generate])
"""For the serve's fuzzing, one controller for all the examples of a test: each example
starts where the one before left the camera (and the MAVLink endpoint's settings), so a
shrunk example would not fail alone.  The first failing one is reported as it is."""


# -- mutating JSON -----------------------------------------------------------------------

@dataclass(frozen=True)
class Payload:
    """What is sent (a body, a message, a file's bytes), the words one of which its refusal
    must contain (none: any words), and where it goes (an API route); shown short when an
    example fails."""

    data: str | bytes
    hints: Hints = frozenset()
    route: str = ""

    def __repr__(self) -> str:
        shown = re.sub(r"(.)\1{39,}", lambda run: f"{run[1]}×{len(run[0])}", repr(self.data))
        return f"Payload({self.route!r}, {shown}, hints={sorted(self.hints)})"

    def _repr_pretty_(self, printer: Any, cycle: bool) -> None:
        printer.text(repr(self))  # (hypothesis would show every field in full)


def encoded(value: object) -> bytes:
    """``value`` as JSON text with NaN, Infinity and -Infinity tokens (which Python's json
    reads) and ``MANY_DIGITS`` as its digits."""
    text = json.dumps(value, allow_nan=True)
    return text.replace(json.dumps(MANY_DIGITS), "1" + "0" * 5000).encode()


def paths(value: object, prefix: tuple[Key, ...] = ()) -> list[tuple[Key, ...]]:
    """The path of every item nested in ``value`` (dict keys and list indices)."""
    if isinstance(value, dict):
        items: Sequence[tuple[Key, object]] = list(value.items())
    elif isinstance(value, list):
        items = list(enumerate(value))
    else:
        return []
    found = []
    for key, child in items:
        found += [(*prefix, key), *paths(child, (*prefix, key))]
    return found


def node(value: Any, path: Sequence[Key]) -> Any:
    """The item of ``value`` at ``path``."""
    for key in path:
        value = value[key]
    return value


def named(path: Sequence[Key]) -> set[str]:
    """The words a refusal of the item at ``path`` may use: its keys (``keyframes`` is
    ``keyframe 2`` in a message, so the singular too)."""
    words = {key for key in path if isinstance(key, str) and key}
    return words | {word.removesuffix("s") for word in words}


def _nudgeable(value: object) -> bool:
    """Whether ``value`` is a number that can be halved (not a bool, not past floats)."""
    return isinstance(value, int | float) and not isinstance(value, bool) and abs(value) < 1e300


def _refused_whole(value: object) -> set[str]:
    """The words for a value that makes the whole text unreadable, wherever it is."""
    return {"nested"} if value is DEEP else {"JSON"} if value is MANY_DIGITS else set()


@st.composite
def mutated(draw: st.DrawFn, base: dict[str, Any], joints: Sequence[str]) -> Payload:
    """``base`` edited once or twice (a value replaced by a bad one, an item deleted,
    an unknown key added, a list grown), as JSON; and the words one of which a refusal of
    it must contain."""
    body = copy.deepcopy(base)
    hints: set[str] = set()
    for _ in range(draw(st.integers(1, 2))):
        edit = draw(st.sampled_from(EDITS))
        every = paths(body)
        lists = [p for p in every if isinstance(node(body, p), list)]
        if edit == "unknown" or not every:
            where = draw(st.sampled_from([(), *[p for p in every
                                                if isinstance(node(body, p), dict)]]))
            key, value = draw(st.sampled_from(UNKNOWN_KEYS)), draw(st.sampled_from(BAD_VALUES))
            node(body, where)[key] = copy.deepcopy(value)
            hints |= {repr(key), *_refused_whole(value)}
        elif edit == "grow" and lists:
            where = draw(st.sampled_from(lists))
            items = node(body, where)
            items.append(copy.deepcopy(items[-1]) if items else 1)
            hints |= named(where)
        elif edit == "nudge" and (numbers := [p for p in every if _nudgeable(node(body, p))]):
            path = draw(st.sampled_from(numbers))
            node(body, path[:-1])[path[-1]] *= draw(st.sampled_from((0.5, -1)))
            hints |= named(path) | set(joints)
        else:
            path = draw(st.sampled_from(every))
            parent = node(body, path[:-1])
            if edit == "delete":
                del parent[path[-1]]
            else:
                value = draw(st.sampled_from(BAD_VALUES))
                parent[path[-1]] = copy.deepcopy(value)  # (edits after this one change it)
                hints |= _refused_whole(value)
            hints |= named(path) | set(joints)  # or the joint it would take out of reach
    return Payload(encoded(body), frozenset(hints))


@st.composite
def malformed(draw: st.DrawFn, base: dict[str, Any], joints: Sequence[str]
              ) -> Payload:
    """A body mutated from ``base``, mostly; else one that is no JSON object at all."""
    how = draw(st.sampled_from(("edit",) * 6 + ("whole", "bytes")))
    if how == "edit":
        return draw(mutated(base, joints))
    if how == "whole":
        whole = draw(st.sampled_from(([], [base], "text", 5, None, True, DEEP)))
        return Payload(encoded(whole), frozenset({"JSON", "nested"}))
    raw = draw(st.binary(max_size=64))
    if not raw:  # no body at all: the API reads it as {} (by design), refused in any words
        return Payload(raw)
    try:
        as_json = json.loads(raw)
    except ValueError:
        return Payload(raw, frozenset({"JSON"}))
    return Payload(raw, frozenset() if isinstance(as_json, dict) else frozenset({"JSON"}))


def assert_refusal(error: object, hints: Hints) -> None:
    """``error`` is a refusal in the project's words: one line, naming the problem (one of
    ``hints``; none given: any words)."""
    assert isinstance(error, str) and error.strip(), f"no error message: {error!r}"
    assert "\n" not in error and "Traceback" not in error, error
    assert not hints or any(word in error for word in hints), (
        f"{error!r} names none of {sorted(hints)}")


# -- the serve's API on one controller ------------------------------------------------------

class Serve:
    """One stepped controller on the simulator, its API on a test server (behind the TCP
    guard with ``access``), and an event loop of its own that the (synchronous) hypothesis
    examples run their requests on."""

    def __init__(self, controller: ServeController, access: Access | None = None) -> None:
        self.controller = controller
        self.loop = asyncio.new_event_loop()
        self.client: Client = self.run(self._started(access))
        bus = state.open_link(bus_name(controller.gimbal)).bus
        self.servos = [bus.servo(axis.servo.id) for axis in controller.gimbal.config.axes]

    async def _started(self, access: Access | None) -> Client:
        app = make_app(self.controller)
        if access is not None:
            protect(app, access)
        client: Client = TestClient(TestServer(app))
        await client.start_server()
        return client

    def run(self, awaitable: Awaitable[T]) -> T:
        """``awaitable``'s result, on the serve's event loop."""
        return self.loop.run_until_complete(awaitable)

    def close(self) -> None:
        self.run(self.client.close())
        self.run(self.loop.shutdown_default_executor())  # asyncio.to_thread's threads
        self.loop.close()

    def goals(self) -> list[int]:
        """The goal positions the simulated servos hold (ticks)."""
        return [servo.mem.get("Goal_Position") for servo in self.servos if servo is not None]

    async def answer(self, request: Awaitable[T], limit_s: float = 5.0) -> tuple[T, bool]:
        """``request``'s answer while simulated time runs on, and whether it had to be cut
        short: a valid request that would wait longer than ``limit_s`` (a move of a day,
        say) is ended with a stop."""
        task = asyncio.ensure_future(request)
        await asyncio.wait([task], timeout=0.05)  # most are answered at once, in no time
        clock = gated(self.controller)
        end = clock.monotonic() + limit_s
        stopped = False
        while not task.done():
            if not stopped and clock.monotonic() > end:
                stopped = True
                await self.post("/api/stop", b"{}")
            assert clock.monotonic() < end + 60.0, "not answered within a minute after a stop"
            await asyncio.to_thread(clock.run, 0.01)
        return task.result(), stopped

    async def post(self, route: str, body: str | bytes) -> tuple[int, Any]:
        """POST ``body`` to ``route``: the status and the JSON answer (it must be JSON)."""
        response = await self.client.post(route, data=body,
                                          headers={"Content-Type": "application/json"})
        return response.status, await json_of(response)

    async def rest(self) -> None:
        """Back to rest, torque on, whatever the request before did (a move, a followed
        setpoint or a rate command, all small); home again once it strays."""
        away = max(abs(v) for v in self.controller.pose.joints) > math.radians(20)
        for route, body in (("/api/stop", {}), ("/api/torque", {"on": True}),
                            *[("/api/home", {"wait": True})] * away):
            (status, answer), _ = await self.answer(self.post(route, encoded(body)))
            assert status == 200, (route, answer)
        await asyncio.to_thread(pass_time, self.controller, 0.3)  # the brake


async def json_of(response: ClientResponse) -> Any:
    """The JSON of an answer (an answer that is not JSON fails the test, showing it)."""
    text = await response.text()
    try:
        return json.loads(text)
    except ValueError:
        raise AssertionError(f"{response.status} answered with no JSON: {text[:300]!r}"
                             ) from None


@contextmanager
def serve(access: Access | None = None) -> Iterator[Serve]:
    with running_controller(stepped=True) as controller:
        rig = Serve(controller, access)
        try:
            yield rig
        finally:
            rig.close()


# Every POST route with a valid body to mutate (GET routes and the stream: see below).
BODIES: tuple[tuple[str, dict[str, Any]], ...] = (
    ("/api/goto", {"euler": [5, -3, 2], "order": "ZYX", "speed": 90, "duration": 2.0,
                   "path": "auto", "wait": False, "dry_run": False}),
    ("/api/goto", {"quat": [1, 0, 0, 0.05]}),
    ("/api/goto", {"joints": [4, 2, -1], "speed": 60}),
    ("/api/goto", {"look_at": [10, 1, 0.5], "path": "orientation"}),
    ("/api/jog", {"axis": "pan", "degrees": 3, "frame": "base", "speed": 60}),
    ("/api/jog", {"axis": [0, 0, 1], "degrees": 2, "frame": "camera", "dry_run": False}),
    ("/api/home", {"speed": 60, "wait": False}),
    ("/api/follow", {"euler": [3, 2, 1], "rate_dps": [0, 0, 1], "frame": "base",
                     "timeout": 0.5}),
    ("/api/rate", {"rate_dps": [0, 0, 5], "frame": "camera", "timeout": 0.2}),
    ("/api/stop", {}),
    ("/api/torque", {"on": True}),
    ("/api/record", {"path": "/tmp/gimbalctl-fuzz.csv"}),
    ("/api/run", {"keyframes": [{"quat": [1, 0, 0, 0.03], "time": 1.0, "speed_dps": 90,
                                 "dwell": 0}], "loops": 1}),
)
JOINT_NAMES = tuple(axis.name for axis in default_config().axes)
TIMED = ("cannot finish in",)
"""A move that cannot be made in the time given (a duration, a keyframe's time) is refused
in motion.py's words, which give the seconds but not the field: "cannot finish in 0.2 s:
the joint limits need at least 0.24 s" (a wording gap in motion.py, taken as it is)."""


@st.composite
def http_requests(draw: st.DrawFn) -> Payload:
    """A malformed body for a POST route, and the words its refusal may name: the field,
    the joint out of reach, or the route's own refusal (record: not over TCP)."""
    route, base = draw(st.sampled_from(BODIES))
    body = draw(malformed(base, JOINT_NAMES))
    hints = (body.hints | {route.rsplit("/", 1)[1], *TIMED}) if body.hints else body.hints
    return replace(body, hints=hints, route=route)


SWEPT: tuple[object, ...] = (NAN, 1e308, HUGE_INT, "5", None, True, {})
"""The values the sweep puts in every field: one of each kind of wrong."""


def swept(base: dict[str, Any], route: str = "", *words: str) -> Iterator[Payload]:
    """``base`` with one field replaced by each of ``SWEPT``: every key, and the first item
    of every list (standing for the others); a refusal names the field, a joint out of
    reach, or one of ``words``."""
    for path in paths(base):
        if isinstance(path[-1], int) and path[-1] > 0:
            continue
        for value in SWEPT:
            body = copy.deepcopy(base)
            node(body, path[:-1])[path[-1]] = value
            hints = {*named(path), *JOINT_NAMES, *TIMED, *words, *_refused_whole(value)}
            yield Payload(encoded(body), frozenset(hints), route)


def sweep() -> list[Payload]:
    """Every route's valid body swept (the route's own refusals name the route: record)."""
    return [case for route, base in BODIES
            for case in swept(base, route, route.rsplit("/", 1)[1])]


def check_request(rig: Serve, request: Payload) -> bool:
    """Send ``request``: a 2xx, or a refusal in words that moved nothing (the serve is put
    back to rest after a request obeyed).  Whether it was refused."""
    ctl = rig.controller
    goals, commands = rig.goals(), ctl.commands
    (status, answer), stopped = rig.run(rig.answer(rig.post(request.route, request.data)))
    assert status < 500, answer
    refused = status >= 400 and not stopped
    if refused:
        assert_refusal(answer.get("error"), request.hints)
        assert rig.goals() == goals, "a refused request moved the servos"
        assert ctl.commands == commands, "a refused request was carried out"
    else:
        rig.run(rig.rest())
    assert ctl.fault is None
    return refused


def test_every_field_of_every_route_takes_each_kind_of_wrong_value() -> None:
    """The sweep, one field at a time, for what the fuzzing's random picks may miss."""
    with serve() as rig:
        for request in sweep():
            try:
                check_request(rig, request)
            except AssertionError as exc:
                raise AssertionError(f"{request}: {exc}") from exc


def test_http_api_refuses_malformed_bodies_in_words_and_nothing_moves() -> None:
    outcomes: Counter[str] = Counter()
    with serve() as rig:
        @settings(STATEFUL, max_examples=80)
        @given(http_requests())
        def example(request: Payload) -> None:
            outcomes["refused" if check_request(rig, request) else "done"] += 1

        example()
    assert outcomes["refused"] > 40 and outcomes["done"] > 2, outcomes  # both were tried


def test_the_bodies_and_messages_fuzzed_are_valid() -> None:
    """Each mutation starts from a valid body or message (record's is refused over TCP
    whatever it holds): else every example would be refused anyway."""
    with serve() as rig:
        async def all_valid() -> None:
            for route, body in BODIES:
                (status, answer), _ = await rig.answer(rig.post(route, encoded(body)))
                assert status == (400 if route == "/api/record" else 200), (route, answer)
                await rig.rest()
            async with rig.client.ws_connect("/api/stream?rate_hz=1") as ws:
                for message in MESSAGES:
                    await ws.send_json(message)
                    assert (await next_reply(ws))["type"] == message["type"]
        rig.run(all_valid())


OTHER_REQUESTS = (  # the GET routes, the stream's query, routes and methods it has not
    ("GET", "/api/status?x=NaN&rate_hz=-1", 200),
    ("GET", "/api/run?loops=1e308", 200),
    ("GET", "/api/stream?rate_hz=NaN", 400),
    ("GET", "/api/stream?rate_hz=inf", 400),
    ("GET", "/api/stream?rate_hz=-1", 400),
    ("GET", "/api/stream?rate_hz=1e308", 400),
    ("GET", "/api/stream?rate_hz=ten", 400),
    ("GET", "/api/stream?rate_hz=", 400),
    ("GET", "/api/goto", 405),
    ("DELETE", "/api/stop", 405),
    ("POST", "/api/status", 405),
    ("POST", "/api/%00", 404),
    ("POST", "/api/goto/extra", 404),
)


def test_other_routes_methods_queries_and_sizes_answer_json() -> None:
    with serve() as rig:
        async def request(method: str, route: str, body: bytes) -> tuple[int, Any]:
            response = await rig.client.request(method, route, data=body)
            return response.status, await json_of(response)

        for method, route, status in OTHER_REQUESTS:
            got, answer = rig.run(request(method, route, b"\xff{NaN"))
            assert got == status, (method, route, answer)
            if status >= 400:
                assert_refusal(answer.get("error"), frozenset())
        got, answer = rig.run(request("POST", "/api/goto", b'{"euler": [' + b"0, " * 400_000
                                      + b"0]}"))
        assert got == 413
        assert_refusal(answer.get("error"), frozenset({"large", "KiB", "MB"}))


TOKEN = "a-token-for-the-fuzzing-0123456789"
header_text = st.text(st.characters(min_codepoint=0x20, max_codepoint=0xFF,
                                    blacklist_characters="\x7f"), max_size=30)
HOSTS = ("127.0.0.1", "localhost", "[::1]", "[::1", "x]", "[zz]", "::1", "localhost:99999",
         "evil.example", "127.0.0.1:8080", "", "[", "]")


@st.composite
def guarded_requests(draw: st.DrawFn) -> tuple[str, dict[str, str]]:
    """A request past serve's TCP guard (security.py): its route and query, and headers
    of text that mean nothing or too much (Host, Origin, Sec-Fetch-Site, the token's)."""
    headers: dict[str, str] = {}
    for name, values in (("Host", st.one_of(st.sampled_from(HOSTS), header_text)),
                         ("Origin", st.one_of(st.sampled_from(("http://127.0.0.1", "null",
                                                               "http://[::1", "http://")),
                                              header_text)),
                         ("Sec-Fetch-Site", st.one_of(st.sampled_from(("same-origin",
                                                                       "cross-site")),
                                                      header_text)),
                         ("Authorization", st.one_of(st.just(f"Bearer {TOKEN}"),
                                                     header_text))):
        if draw(st.booleans()):
            headers[name] = draw(values)
    query = draw(st.sampled_from(("", f"?token={TOKEN}", "?token=", "?token=%ff%00")))
    return draw(st.sampled_from(("/api/status", "/api/nothing", "/"))) + query, headers


def test_the_tcp_guard_refuses_odd_headers_in_json() -> None:
    """Serve's API on TCP, guarded as ``serve --http`` guards it (a token, so every rule
    applies): whatever the headers say, an answer or a refusal in JSON, never a 500."""
    with serve(Access("127.0.0.1", TOKEN)) as rig:
        async def request(route: str, headers: dict[str, str]) -> tuple[int, str]:
            response = await rig.client.get(route, headers=headers)
            return response.status, await response.text()

        @settings(FUZZ, max_examples=80)
        @given(guarded_requests())
        def example(sent: tuple[str, dict[str, str]]) -> None:
            route, headers = sent
            status, text = rig.run(request(route, headers))
            assert status < 500, (status, text[:200])
            if route.startswith("/api/") or status in (401, 403, 421):  # (/: the panel's)
                answer = json.loads(text)
                if status >= 400:
                    assert_refusal(answer.get("error"), frozenset())

        example()


# -- the WebSocket -------------------------------------------------------------------------

MESSAGES: tuple[dict[str, Any], ...] = (
    {"type": "follow", "euler": [3, 2, 1], "timeout": 0.5},
    {"type": "follow", "joints": [2, 1, 0], "rate_dps": [0, 0, 1], "frame": "base"},
    {"type": "follow", "euler": [1, -1, 0], "order": "zyx", "rate_dps": [1, 0, 0]},
    {"type": "follow", "look_at": [10, -1, 1], "timeout": 0.3},
    {"type": "rate", "rate_dps": [0, 0, 5], "frame": "camera", "timeout": 0.2},
    {"type": "stop"},
)


@st.composite
def stream_messages(draw: st.DrawFn) -> Payload:
    """A malformed WebSocket message (text, or a binary frame) and the words its error may
    name: as for the API's bodies, or the type of message."""
    how = draw(st.sampled_from(("edit", "edit", "edit", "text", "binary")))
    if how == "text":
        return Payload(draw(st.text(st.characters(exclude_categories=["Cs"]), max_size=40)))
    if how == "binary":
        return Payload(draw(st.binary(max_size=40)))
    body = draw(malformed(draw(st.sampled_from(MESSAGES)), JOINT_NAMES))
    assert isinstance(body.data, bytes)
    hints = (body.hints | {"type"}) if body.hints else body.hints
    return Payload(body.data.decode(errors="replace"), hints)


async def next_reply(ws: ClientWebSocketResponse) -> dict[str, Any]:
    """The next answer on the stream that is not a status (those interleave)."""
    try:
        async with asyncio.timeout(ANSWER_S):
            while True:
                message = await ws.receive()
                assert message.type == WSMsgType.TEXT, f"the stream closed or failed: {message}"
                data: dict[str, Any] = json.loads(message.data)
                if data.get("type") != "status":
                    return data
    except TimeoutError:  # (pytest.fail's BaseException would break the event loop)
        raise AssertionError(f"no answer on the stream within {ANSWER_S:g} s") from None


class Stream:
    """One WebSocket to the serve's stream for all the examples; a new one after a failed
    example (the next example, or hypothesis's replay of it, starts clean)."""

    def __init__(self, rig: Serve) -> None:
        self.rig = rig
        self.ws: ClientWebSocketResponse = rig.run(self._opened())

    async def _opened(self) -> ClientWebSocketResponse:
        return await self.rig.client.ws_connect("/api/stream?rate_hz=1")

    def exchange(self, message: str | bytes) -> dict[str, Any]:
        """Send ``message``; the answer to it."""
        async def exchange() -> dict[str, Any]:
            ws = self.ws
            await (ws.send_str(message) if isinstance(message, str) else ws.send_bytes(message))
            return await next_reply(ws)
        return self.rig.run(exchange())

    def close(self) -> None:
        with contextlib.suppress(Exception):  # (a stream that failed may not close cleanly)
            self.rig.run(asyncio.wait_for(self.ws.close(), 2.0))

    def reopen(self) -> None:
        self.close()
        self.ws = self.rig.run(self._opened())


def check_stream_message(rig: Serve, stream: Stream, message: Payload) -> bool:
    """Send ``message`` on ``stream``: an answer, or an error in words that moved nothing;
    then the stream is still open and obeys a stop (which ends what the message started).
    Whether it was refused."""
    ctl = rig.controller
    goals, commands = rig.goals(), ctl.commands
    try:
        reply = stream.exchange(message.data)
        refused = reply.get("type") == "error"
        if refused:
            assert_refusal(reply.get("error"), message.hints)
            assert rig.goals() == goals, "a refused message moved the servos"
            assert ctl.commands == commands, "a refused message was carried out"
        else:
            assert reply.get("type") in ("follow", "rate", "stop"), reply
        assert stream.exchange('{"type": "stop"}') == {"type": "stop", "stopped": True}
    except BaseException:
        stream.reopen()
        raise
    if not refused:
        pass_time(ctl, 0.3)  # the brake
    return refused


def test_stream_answers_every_bad_message_and_stays_open() -> None:
    outcomes: Counter[bool] = Counter()  # refused or not
    with serve() as rig:
        stream = Stream(rig)
        try:
            for base in MESSAGES:
                for message in swept(base, "", "type"):
                    assert isinstance(message.data, bytes)
                    message = replace(message, data=message.data.decode())
                    outcomes[check_stream_message(rig, stream, message)] += 1

            @settings(STATEFUL, max_examples=60)
            @given(stream_messages())
            def example(message: Payload) -> None:
                outcomes[check_stream_message(rig, stream, message)] += 1

            example()
        finally:
            stream.close()
    assert outcomes[True] > 80 and outcomes[False] > 10, outcomes  # refused, obeyed


# -- MAVLink -------------------------------------------------------------------------------

F32 = (NAN, INF, -INF, 3.4e38, -3.4e38, 1e30, -1e30, 1e-40, 0.0, -0.0, 0.5, -1.0, -2.0,
       -3.0, 150.0, 154.0, 255.0, 256.0, 1e5, -1e5)
"""MAVLink floats (float32) worth a try: those that mean nothing or too much, and the
ids and angles the handlers look for."""
f32 = st.one_of(st.sampled_from(F32), st.floats(width=32))
int32 = st.sampled_from((0, 1, -1, 2**31 - 1, -2**31, 470_000_000, 80_000_000))
R = math.radians
VALID_PARAMS = {  # a valid COMMAND_LONG of every command mavlink.py handles
    511: (285, 100_000, 0, 0, 0, 0, 0),  # the attitude status at 10 Hz
    512: (283, 0, 0, 0, 0, 0, 0),  # GIMBAL_DEVICE_INFORMATION, once
    1000: (-10, 20, NAN, NAN, 0, 0, 0),  # pitch 10° down, yaw 20° right
    1001: (-1, -1, -1, -1, 0, 0, 0),  # who is in control: unchanged
    195: (0, 0, 0, 0, 47.001, 8.001, 480),  # a point 111 m north, 20 m below
    197: (0, 0, 0, 0, 0, 0, 0),  # no region of interest: neutral
}
HANDLED = tuple(VALID_PARAMS)
READ = {511: (0, 1), 512: (0,), 1000: (0, 1, 2, 3, 4, 6), 1001: (0, 1, 2, 3, 6),
        195: (0, 4, 5, 6), 197: (0,)}  # the parameters each reads (the others: ignored)
UNKNOWN_COMMANDS = (0, 176, 205, 65535)  # none it handles: UNSUPPORTED
VALID_PARAMS.update(dict.fromkeys(UNKNOWN_COMMANDS, (0, 0, 0, 0, 0, 0, 0)))
LOOK = list(frames.pitch_yaw(R(-10), R(20)).as_wxyz())  # a valid attitude setpoint


@dataclass(frozen=True)
class Mav:
    """One MAVLink message to send: its pymavlink ``*_send`` name and arguments after the
    target, whether it is a command (answered by an ACK), and whether it may move the
    camera (one that means nothing must not)."""

    kind: str
    args: tuple[Any, ...]
    command: int | None = None
    may_move: bool = True


def _no_setpoint(flags: int, q: Sequence[float], spin: Sequence[float]) -> bool:
    """Whether an attitude setpoint means nothing: no retract or neutral, a quaternion
    with a NaN or zero, and no finite rate (mavlink.py's docstring: it moves nothing)."""
    return (not flags & (frames.RETRACT | frames.NEUTRAL) and frames.setpoint(q) is None
            and not any(math.isfinite(v) for v in spin))


def _edited(draw: st.DrawFn, fields: Sequence[Any],
            choices: Sequence[tuple[int, st.SearchStrategy[Any]]]) -> list[Any]:
    """``fields`` with none to three of them drawn anew: (index, what from) in ``choices``."""
    edited = list(fields)
    for _ in range(draw(st.sampled_from((0, 1, 2, 2, 3, 3)))):
        index, values = draw(st.sampled_from(choices))
        edited[index] = draw(values)
    return edited


def _int32(value: float) -> int:
    """``value`` as COMMAND_INT's x and y carry it: rounded and clamped (NaN: 0)."""
    if math.isnan(value):
        return 0
    return max(-2**31, min(2**31 - 1, round(value) if math.isfinite(value) else
                           int(math.copysign(2**31, value))))


def command_long(command: int, p: Sequence[float]) -> Mav:
    return Mav("command_long", (command, 0, *p), command)


def command_int(command: int, p: Sequence[float], x: int, y: int, frame: int) -> Mav:
    """COMMAND_INT: p's 1st to 4th and 7th, x and y for the 5th and 6th."""
    return Mav("command_int", (frame, command, 0, 0, *p[:4], x, y, p[6]), command)


def set_attitude(kind: str, flags: int, device: int, q: Sequence[float],
                 spin: Sequence[float]) -> Mav:
    """GIMBAL_DEVICE_SET_ATTITUDE (no device field) or GIMBAL_MANAGER_SET_ATTITUDE."""
    head = (flags,) if kind == "gimbal_device_set_attitude" else (flags, device)
    mine = kind == "gimbal_device_set_attitude" or device in (0, GIMBAL)
    return Mav(kind, (*head, list(q), *spin), may_move=mine and not _no_setpoint(flags, q, spin))


def set_pitchyaw(flags: int, device: int, angles: Sequence[float]) -> Mav:
    """GIMBAL_MANAGER_SET_PITCHYAW: pitch, yaw (rad), their rates (rad/s)."""
    return Mav("gimbal_manager_set_pitchyaw", (flags, device, *angles),
               may_move=device in (0, GIMBAL) and any(math.isfinite(v) for v in angles))


def autopilot_state(q: Sequence[float], yaw_rate: float) -> Mav:
    """AUTOPILOT_STATE_FOR_GIMBAL_DEVICE: the vehicle's attitude; it moves nothing itself."""
    return Mav("autopilot_state_for_gimbal_device",
               (0, list(q), 0, NAN, NAN, NAN, 0, yaw_rate, 0, 0), may_move=False)


VALID_PITCHYAW = (R(-10), R(20), NAN, NAN)
SET_ATTITUDES = ("gimbal_device_set_attitude", "gimbal_manager_set_attitude")


@st.composite
def mavlink_messages(draw: st.DrawFn) -> Mav:
    """A message of every kind the endpoint handles, valid or with fields that mean nothing
    or too much: NaN, ±Inf, float32's largest, negative and out-of-range values."""
    kind = draw(st.sampled_from(("command_long", "command_long", "command_int",
                                 "gimbal_device_set_attitude", "gimbal_manager_set_attitude",
                                 "gimbal_manager_set_pitchyaw",
                                 "autopilot_state_for_gimbal_device")))
    flags = st.integers(0, 0xFFFF)
    devices = st.sampled_from((0, GIMBAL, 1, 171, 255))
    if kind in ("command_long", "command_int"):
        command = draw(st.sampled_from((*HANDLED, *HANDLED, *UNKNOWN_COMMANDS)))
        read = READ.get(command, range(7))
        p = _edited(draw, VALID_PARAMS[command], [(i, f32) for i in (*read, *read, *range(7))])
        if kind == "command_long":
            return command_long(command, p)
        # x, y: the location in degrees × 1e7 (a command without: p5, p6 as they are)
        scale = 1e7 if command == 195 else 1
        x, y, frame = _edited(draw, (_int32(p[4] * scale), _int32(p[5] * scale), 0),
                              [(0, int32), (1, int32), (2, st.integers(0, 255))])
        return command_int(command, p, x, y, frame)
    if kind == "autopilot_state_for_gimbal_device":
        return autopilot_state(_edited(draw, LOOK, [(i, f32) for i in range(4)]), draw(f32))
    if kind == "gimbal_manager_set_pitchyaw":
        f, device, *angles = _edited(draw, (0, GIMBAL, *VALID_PITCHYAW),
                                     [(0, flags), (1, devices),
                                      *((i, f32) for i in range(2, 6))])
        return set_pitchyaw(f, device, angles)
    f, device, *q, x, y, z = _edited(draw, (0, GIMBAL, *LOOK, NAN, NAN, NAN),
                                     [(0, flags), (1, devices),
                                      *((i, f32) for i in range(2, 9))])
    return set_attitude(kind, f, device, q, (x, y, z))


SWEPT_F32 = (NAN, INF, 3.4e38)


def mavlink_sweep() -> list[Mav]:
    """Every parameter each command reads, and every field of each message, replaced by
    each of ``SWEPT_F32`` (one at a time); DO_SET_ROI_LOCATION in every frame."""
    def each(fields: Sequence[float], indices: Sequence[int]) -> Iterator[list[float]]:
        for i in indices:
            for value in SWEPT_F32:
                yield [*fields[:i], value, *fields[i + 1:]]

    sweep = [command_long(c, p) for c in HANDLED for p in each(VALID_PARAMS[c], READ[c])]
    sweep += [command_long(c, VALID_PARAMS[c]) for c in UNKNOWN_COMMANDS]
    roi = VALID_PARAMS[195]
    sweep += [command_int(195, roi, round(roi[4] * 1e7), round(roi[5] * 1e7), frame)
              for frame in (0, 1, 2, 3, 5, 6, 10, 11, 255)]
    sweep += [command_int(195, roi, x, y, 6) for x, y in ((2**31 - 1, 0), (0, -2**31))]
    # (The quaternion's components all go the same way: two stand for the four.)
    sweep += [set_attitude(kind, 0, GIMBAL, q, (NAN, NAN, NAN)) for kind in SET_ATTITUDES
              for q in each(LOOK, (0, 1))]
    sweep += [set_attitude(SET_ATTITUDES[1], 0, 1, LOOK, (NAN, NAN, NAN))]  # another gimbal
    sweep += [set_attitude(SET_ATTITUDES[0], 0, GIMBAL, [NAN] * 4, spin)
              for spin in each((NAN, NAN, NAN), range(3))]
    sweep += [set_pitchyaw(0, GIMBAL, angles) for angles in each(VALID_PITCHYAW, range(4))]
    sweep += [autopilot_state(q, NAN) for q in each(LOOK, (0, 1))]
    return sweep


ANSWERS = (ML.MAV_RESULT_ACCEPTED, ML.MAV_RESULT_DENIED, ML.MAV_RESULT_UNSUPPORTED,
           ML.MAV_RESULT_FAILED)


def keeps_running(controller: ServeController, peer: Peer, *, heartbeat: bool) -> None:
    """The endpoint answers a valid command and (``heartbeat``) still sends its heartbeat
    (the command sets the heartbeat's rate back to 50 Hz, if a fuzzed one changed it);
    meanwhile a setpoint handed to the loop before is taken up."""
    assert peer.command(ML.MAV_CMD_SET_MESSAGE_INTERVAL, 0, 20_000, timeout=ACK_S
                        ) == ML.MAV_RESULT_ACCEPTED, "no ACK for a valid command"
    peer.drain()
    pass_time(controller, 0.03)
    if heartbeat:
        assert peer.receive("HEARTBEAT", timeout=1.0) is not None, "no heartbeat"


def assert_within_limits(controller: ServeController) -> None:
    """The joints, measured and commanded, within their configured limits."""
    pose = controller.pose
    for joint, angle, goal in zip(controller.gimbal.model.joints, pose.joints, pose.goals,
                                  strict=True):
        for value, margin in ((goal, 1e-6), (angle, math.radians(1.0))):
            assert joint.min_rad - margin <= value <= joint.max_rad + margin, (
                f"{joint.name} at {math.degrees(value):g}° beyond its limits "
                f"{math.degrees(joint.min_rad):g}..{math.degrees(joint.max_rad):g}°")


def send(peer: Peer, message: Mav) -> int | None:
    """Send ``message`` to the gimbal; a command's ACK result (None: no ACK in 10 s)."""
    if message.kind == "command_long":
        command, _, *params = message.args
        return peer.command(command, *params, timeout=ACK_S)
    if message.kind == "command_int":
        frame, command, _, _, *params, x, y, z = message.args
        return peer.command_int(command, frame, tuple(params), x, y, z, timeout=ACK_S)
    getattr(peer.mav, f"{message.kind}_send")(1, GIMBAL, *message.args)
    return None


STREAM_COMMANDS = (511, 512)  # those that change what the streams' thread sends


def check_message(controller: ServeController, peer: Peer, message: Mav, count: int) -> int | None:
    """Send ``message`` (the ``count``-th): an ACK for a command (the result, else None);
    after it the endpoint keeps running, nothing moved for a command refused or a message
    that means nothing, and the joints are within their limits.

    The heartbeat is looked for after every command to the streams' thread, whose state
    (intervals, due times) only they change, and after every eighth message: waiting for
    one is what costs most on a busy machine."""
    peer.drain()
    commands = controller.commands
    result = send(peer, message)
    if message.command is not None:
        assert result in ANSWERS, f"{message}: answered {result} (None: silence)"
    keeps_running(controller, peer,
                  heartbeat=message.command in STREAM_COMMANDS or count % 8 == 0)
    refused = message.command is not None and result != ML.MAV_RESULT_ACCEPTED
    if refused or not message.may_move:
        assert controller.commands == commands, f"{message} moved the camera"
    assert_within_limits(controller)
    return result


def test_mavlink_refuses_nonsense_and_keeps_running_within_the_limits() -> None:
    outcomes: Counter[int | None] = Counter()  # the ACKs' results (None: no ACK due)
    with mavlink_rig(home=(47.0, 8.0, 500.0)) as rig:
        ctl, peer = rig.controller, rig.peer
        for message in mavlink_sweep():
            outcomes[check_message(ctl, peer, message, outcomes.total())] += 1

        @settings(STATEFUL, max_examples=50)
        @given(mavlink_messages())
        def example(message: Mav) -> None:
            outcomes[check_message(ctl, peer, message, outcomes.total())] += 1

        example()
        keeps_running(ctl, peer, heartbeat=True)
        # Whoever the fuzzing left in control, and wherever: a plain command still moves it.
        assert peer.command(ML.MAV_CMD_DO_GIMBAL_MANAGER_CONFIGURE, 0, 0, 0, 0
                            ) == ML.MAV_RESULT_ACCEPTED
        assert peer.command(ML.MAV_CMD_DO_GIMBAL_MANAGER_PITCHYAW, 0, -45, NAN, NAN
                            ) == ML.MAV_RESULT_ACCEPTED
        pass_time(ctl, 2.0)
        assert math.degrees(ctl.pose.joints[0]) == pytest.approx(45.0, abs=0.6)
    # Commands refused and obeyed, and messages that have no answer, all were tried.
    assert min(outcomes[ML.MAV_RESULT_ACCEPTED], outcomes[ML.MAV_RESULT_DENIED],
               outcomes[ML.MAV_RESULT_UNSUPPORTED], outcomes[None]) >= 5, outcomes


# -- config files ----------------------------------------------------------------------------

REPO = Path(__file__).resolve().parents[2]
CONFIG_FILES = (REPO / "gimbalctl" / "config" / "builtin.toml",
                *sorted((REPO / "configs").glob("*.toml")))
EVERY_KEY = """
[mavlink]
connection = "udpout:127.0.0.1:14550"
system_id = 1
component_id = 154
status_hz = 10.0
home = [47.0, 8.0, 500.0]
"""
CONFIG_VALUES: tuple[object, ...] = (
    NAN, INF, -INF, 1e308, -1e308, HUGE_INT, -HUGE_INT, MANY_DIGITS, 2**63, -1, 0, -0.0,
    0.5, 1e-300, "", " ", "x", "nan", "dynamixel2", True, False, [], [1, 2, 3], {},
    {"x": 1}, datetime.date(1979, 5, 27), datetime.time(7, 32))


def toml_key(key: str) -> str:
    bare = key and all(c.isascii() and (c.isalnum() or c in "_-") for c in key)
    return key if bare else json.dumps(key)


def toml_value(value: object) -> str:
    """``value`` as a TOML literal (inline tables and arrays nest)."""
    if value is MANY_DIGITS:
        return "1" + "0" * 5000
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float) and not math.isfinite(value):
        return "nan" if math.isnan(value) else "inf" if value > 0 else "-inf"
    if isinstance(value, int | float):
        return repr(value)
    if isinstance(value, str):
        return json.dumps(value).replace("\x7f", "\\u007f")
    if isinstance(value, datetime.date | datetime.time):
        return value.isoformat()
    if isinstance(value, list):
        return "[" + ", ".join(toml_value(v) for v in value) + "]"
    assert isinstance(value, dict)
    return "{ " + ", ".join(f"{toml_key(k)} = {toml_value(v)}" for k, v in value.items()) + " }"


def toml_text(data: dict[str, Any]) -> str:
    """``data`` as a TOML document: its tables and arrays of tables as sections."""
    lines, sections = [], []
    for key, value in data.items():
        if isinstance(value, dict) or (isinstance(value, list) and value
                                       and all(isinstance(v, dict) for v in value)):
            sections.append((key, value))
        else:
            lines.append(f"{toml_key(key)} = {toml_value(value)}")
    for key, value in sections:
        for table in [value] if isinstance(value, dict) else value:
            header = f"[{toml_key(key)}]" if isinstance(value, dict) else f"[[{toml_key(key)}]]"
            lines += ["", header, *(f"{toml_key(k)} = {toml_value(v)}" for k, v in table.items())]
    return "\n".join(lines) + "\n"


def _config_bases() -> list[dict[str, Any]]:
    import tomllib

    bases = [tomllib.loads(path.read_text()) for path in CONFIG_FILES]
    every = tomllib.loads(CONFIG_FILES[0].read_text() + EVERY_KEY)
    every["axes"][0]["max_jerk_dps3"] = 7200.0
    every["control"]["follow_timeout_s"] = 1.0
    return [*bases, every]


CONFIG_BASES = _config_bases()


@st.composite
def config_texts(draw: st.DrawFn) -> Payload:
    """A config file's bytes, mutated from a valid one: values replaced (wrong types, NaN,
    huge, negative), keys deleted or unknown ones added, axes dropped or repeated; or the
    text itself cut short, a line doubled, bytes that are no text put in."""
    data = copy.deepcopy(draw(st.sampled_from(CONFIG_BASES)))
    for _ in range(draw(st.integers(1, 3))):
        every = paths(data)
        path = draw(st.sampled_from(every))
        parent = node(data, path[:-1])
        edit = draw(st.sampled_from(EDITS))
        if edit == "replace":
            parent[path[-1]] = copy.deepcopy(draw(st.sampled_from(CONFIG_VALUES)))
        elif edit == "delete":
            del parent[path[-1]]
        elif edit == "unknown":
            tables = [p for p in [(), *every] if isinstance(node(data, p), dict)]
            key = draw(st.sampled_from((*UNKNOWN_KEYS, "Name", "max_speed", "servos")))
            node(data, draw(st.sampled_from(tables)))[key] = 1
        elif edit == "nudge" and _nudgeable(node(data, path)):
            parent[path[-1]] *= draw(st.sampled_from((0.5, -1)))
        elif edit == "grow" and isinstance(node(data, path), list):
            items = node(data, path)
            items.append(copy.deepcopy(items[-1]) if items else 1)
    text = toml_text(data).encode()
    how = draw(st.sampled_from(("as is",) * 6 + ("cut", "double", "bytes")))
    at = draw(st.integers(0, len(text)))
    if how == "cut":
        text = text[:at]
    elif how == "double":
        start = text.rfind(b"\n", 0, at) + 1
        end = text.find(b"\n", at) + 1 or len(text)
        text = text[:end] + text[start:end] + text[end:]
    elif how == "bytes":
        text = text[:at] + draw(st.binary(min_size=1, max_size=8)) + text[at:]
    return Payload(text)


def own_words(message: str, path: str) -> str:
    """A config error's message without the file's name nor the digits of a huge number
    it echoes (10**400 is the user's own): what its length is judged by."""
    return re.sub(r"\d{20,}", "…", message.replace(path, "rig.toml"))


def test_config_mutations_load_or_fail_in_one_line(tmp_path: Path) -> None:
    path = tmp_path / "rig.toml"
    loads: Counter[bool] = Counter()

    @settings(FUZZ, max_examples=120)
    @given(config_texts())
    def example(mutant: Payload) -> None:
        assert isinstance(mutant.data, bytes)
        path.write_bytes(mutant.data)
        try:
            load_config(path)
        except ConfigError as exc:
            message = str(exc)
            assert message.startswith(f"{path}: "), message
            assert "\n" not in message and "Traceback" not in message, message
            assert len(own_words(message, str(path))) < 200, message
            loaded = False
        else:
            loaded = True
        # The command line's words for the same file: exit 2 and one line, or it is fine.
        done = cli("config", "check", str(path))
        assert done.returncode == (0 if loaded else 2), done
        if not loaded:
            assert done.stderr.count("\n") == 1 and done.stderr.startswith("gimbalctl: error:"), (
                done.stderr)
        loads[loaded] += 1

    example()
    assert loads[False] > 50 and loads[True] > 5, loads  # refused and loaded, both tried


CONFIG_SWEPT: tuple[object, ...] = (NAN, HUGE_INT, -1, "x", [], None)  # None: deleted


def test_every_key_of_every_config_takes_each_kind_of_wrong_value() -> None:
    """The sweep, one key at a time (every key and list item of every config fuzzed), for
    what the random picks may miss; parsed, not written and loaded, to be quick."""
    for base in CONFIG_BASES:
        for path in paths(base):
            for value in CONFIG_SWEPT:
                data = copy.deepcopy(base)
                if value is None:
                    del node(data, path[:-1])[path[-1]]
                else:
                    node(data, path[:-1])[path[-1]] = value
                try:
                    parse_config(data, "rig.toml")
                except ConfigError as exc:
                    message = str(exc)
                    assert message.startswith("rig.toml: ") and "\n" not in message, message
                    assert len(own_words(message, "rig.toml")) < 200, message
                except Exception as exc:
                    raise AssertionError(f"{path} = {value!r}: {exc!r}") from exc


def test_the_configs_fuzzed_are_valid() -> None:
    """Each mutation starts from a config that loads: else every example would be refused
    anyway, and the fuzzing would test little."""
    for data in CONFIG_BASES:
        parse_config(data)
    assert len(CONFIG_BASES) == len(CONFIG_FILES) + 1 >= 3
