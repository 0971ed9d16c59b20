"""SimBus: the shared half-duplex line — frames host bytes, dispatches, collects replies.

Each protocol family frames the stream its own way (Protocol 2.0 has its own header;
Protocol 1.0 and Feetech share one), so one bus can carry several families.  Replies are
returned in wire order; the transports put them on the wire with each servo's delay.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Sequence
from typing import Literal, NamedTuple

from firmware_sim.models import Fault
from firmware_sim.protocols import BROADCAST_ID, Framer, Packet, dynamixel1, dynamixel2, feetech
from firmware_sim.servo import Request, SimServo

Family = Literal["dynamixel2", "p1"]  # p1: Dynamixel Protocol 1.0 and Feetech share framing


class Reply(NamedTuple):
    """One frame a servo puts on the wire in answer to the host."""

    servo_id: int  # the sender (0xFE for Fast Sync/Bulk Read combined packets)
    frame: bytes  # exact bytes on the wire
    delay_s: float  # the sender's Return Delay Time before the frame starts


# What each unicast instruction counts as for Status Return Level.
_DYNAMIXEL2_REQUEST: dict[int, Request] = {dynamixel2.PING: "ping", dynamixel2.READ: "read"}
_P1_REQUEST: dict[int, Request] = {dynamixel1.PING: "ping", dynamixel1.READ: "read"}
_READS: dict[str, frozenset[int]] = {
    "dynamixel2": frozenset({dynamixel2.PING, dynamixel2.READ, dynamixel2.SYNC_READ,
                             dynamixel2.FAST_SYNC_READ, dynamixel2.BULK_READ,
                             dynamixel2.FAST_BULK_READ}),
    "p1": frozenset({dynamixel1.PING, dynamixel1.READ, feetech.SYNC_READ, dynamixel1.BULK_READ}),
}


def family_of(servo: SimServo) -> Family:
    """The framing family a servo listens with."""
    return "dynamixel2" if servo.model.protocol == "dynamixel2" else "p1"


class _Listeners(NamedTuple):
    """Which servos hear each family at the line's baud, in bus order and by ID, and what
    that was worked out from: the servos, the baud and each servo's ``link_changes``."""

    servos: list[SimServo]
    baudrate: int
    changes: list[int]
    heard: dict[Family, tuple[SimServo, ...]]
    by_id: dict[Family, dict[int, tuple[SimServo, ...]]]


class SimBus:
    """Simulated servos on one line at ``baudrate``."""

    def __init__(self, servos: Iterable[SimServo] = (), baudrate: int = 1_000_000) -> None:
        self.servos: list[SimServo] = list(servos)
        self.baudrate = baudrate
        self.changes = 0  # instructions heard that may change a servo (not ping or read)
        self._framers: dict[Family, Framer] = {"dynamixel2": Framer(dynamixel2.parse),
                                                "p1": Framer(dynamixel1.parse)}
        self._heard: _Listeners | None = None

    def servo(self, servo_id: int) -> SimServo | None:
        """The servo with this current ID, powered or not."""
        return next((s for s in self.servos if s.servo_id == servo_id), None)

    def feed(self, data: bytes) -> list[Reply]:
        """Host bytes in (any chunking); the replies to the frames they complete, in order."""
        frames: list[tuple[int, Family, Packet]] = []
        for family, framer in self._framers.items():
            frames += [(end, family, packet) for end, packet in framer.feed(data)]
        if len(frames) > 1:
            frames.sort(key=lambda frame: frame[0])
        replies: list[Reply] = []
        for _, family, packet in frames:
            if packet.instruction not in _READS[family]:
                self.changes += 1
            dispatch = self._dispatch_dynamixel2 if family == "dynamixel2" else self._dispatch_p1
            replies += dispatch(packet)
        return replies

    def line_idle(self) -> None:
        """The line was silent past the inter-byte timeout (1.5 ms, e-Manual "Byte to Byte
        Time"): every servo drops its half-received frame and waits for a new header."""
        for framer in self._framers.values():
            framer.drop_partial()

    def advance(self, dt: float) -> None:
        """Physics of every powered servo over ``dt`` seconds."""
        for servo in self.servos:
            if servo.powered:
                servo.advance(dt)

    def to_state(self) -> dict[str, object]:
        """A JSON-able snapshot of the line and its servos."""
        return {"baudrate": self.baudrate, "servos": [s.to_state() for s in self.servos]}

    @classmethod
    def from_state(cls, d: dict[str, object]) -> SimBus:
        """Rebuild a bus from ``to_state`` output."""
        servos, baudrate = d["servos"], d["baudrate"]
        if not isinstance(servos, list) or not isinstance(baudrate, int):
            raise ValueError("bus state needs a 'servos' list and an integer 'baudrate'")
        return cls((SimServo.from_state(s) for s in servos), baudrate)

    # ---- shared ----------------------------------------------------------------------

    def _listening(self) -> _Listeners:
        """Who hears what, as the servos stand when an instruction starts; worked out
        again only when a servo, the baud or a servo's power, ID or baud has changed
        (every instruction asks, and these change seldom)."""
        heard, changes = self._heard, [s.link_changes for s in self.servos]
        if (heard is not None and heard.changes == changes and heard.baudrate == self.baudrate
                and heard.servos == self.servos):
            return heard
        listeners: dict[Family, tuple[SimServo, ...]] = {}
        by_id: dict[Family, dict[int, tuple[SimServo, ...]]] = {}
        for family in ("dynamixel2", "p1"):
            found = listeners[family] = tuple(
                s for s in self.servos if family_of(s) == family and s.hears(self.baudrate))
            ids = by_id[family] = {}
            for servo in found:
                ids[servo.servo_id] = (*ids.get(servo.servo_id, ()), servo)
        self._heard = _Listeners(list(self.servos), self.baudrate, changes, listeners, by_id)
        return self._heard

    def _listeners(self, family: Family) -> tuple[SimServo, ...]:
        return self._listening().heard[family]

    def _addressed(self, family: Family, servo_id: int) -> tuple[SimServo, ...]:
        return self._listening().by_id[family].get(servo_id, ())

    def _by_id(self, family: Family) -> dict[int, tuple[SimServo, ...]]:
        """The listening servos by ID: what a group instruction addresses, looked up once
        for all its IDs."""
        return self._listening().by_id[family]

    def _chain(self, family: Family, requests: list[tuple[int, int, int]],
               ) -> list[tuple[SimServo, Fault, bytes]]:
        """Read (id, address, length) in order; a silent servo breaks the chain after it."""
        answers: list[tuple[SimServo, Fault, bytes]] = []
        by_id = self._by_id(family)
        for servo_id, address, length in requests:
            servo = next(iter(by_id.get(servo_id, ())), None)
            if servo is None or not servo.answers("read"):
                break
            fault, data = servo.read(address, length)
            answers.append((servo, fault, data))
        return answers

    @staticmethod
    def _unicast(servos: Sequence[SimServo], request: Request,
                 run: Callable[[SimServo], tuple[Fault, bytes]],
                 status: Callable[[int, int, bytes], bytes], *, reply_first: bool = False,
                 ) -> list[Reply]:
        """Run an instruction on each addressed servo and build its status reply.

        ``reply_first``: the status leaves before the instruction takes effect (reboot, reset).
        The reply comes from the ID, and follows the Status Return Level, the servo had
        when it heard the instruction.
        """
        replies: list[Reply] = []
        for servo in servos:
            servo_id, delay, answers = servo.servo_id, servo.return_delay_s, servo.answers(request)
            if reply_first:
                frame = status(servo_id, servo.status_error(Fault.OK), b"")
                run(servo)
            else:
                fault, data = run(servo)
                frame = status(servo_id, servo.status_error(fault), data)
            if answers:
                replies.append(Reply(servo_id, frame, delay))
        return replies

    # ---- Protocol 2.0 ------------------------------------------------------------------

    def _dispatch_dynamixel2(self, packet: Packet) -> list[Reply]:
        inst, params, target = packet.instruction, packet.params, packet.servo_id
        request = _DYNAMIXEL2_REQUEST.get(inst, "other")
        if not packet.intact:
            if target == BROADCAST_ID:
                return []
            return self._unicast(self._addressed("dynamixel2", target), request,
                                 lambda s: (Fault.CRC, b""), dynamixel2.status_packet)
        if target != BROADCAST_ID:
            return self._dynamixel2_unicast(self._addressed("dynamixel2", target), inst, params,
                                            request)
        if inst == dynamixel2.PING:
            ordered = sorted(self._listeners("dynamixel2"), key=lambda s: s.servo_id)
            return self._dynamixel2_unicast(ordered, inst, params, "ping")
        if inst in (dynamixel2.SYNC_READ, dynamixel2.FAST_SYNC_READ, dynamixel2.BULK_READ,
                    dynamixel2.FAST_BULK_READ):
            return self._dynamixel2_group_read(inst, params)
        if inst == dynamixel2.SYNC_WRITE:
            self._sync_write("dynamixel2", params, 2)
        elif inst == dynamixel2.BULK_WRITE:
            self._dynamixel2_bulk_write(params)
        elif inst == dynamixel2.FACTORY_RESET and params[:1] in (b"", b"\xff"):
            pass  # broadcast Reset All is refused (firmware 42 and later)
        elif inst != dynamixel2.READ:
            self._dynamixel2_unicast(self._listeners("dynamixel2"), inst, params, request)
        return []

    def _dynamixel2_unicast(self, servos: Sequence[SimServo], inst: int, params: bytes,
                            request: Request) -> list[Reply]:
        status = dynamixel2.status_packet
        if inst == dynamixel2.REBOOT:
            return self._unicast(servos, request, _reboot, status, reply_first=True)
        if inst == dynamixel2.FACTORY_RESET:
            option = params[0] if params else 0xFF
            if option not in (0xFF, 0x01, 0x02):
                return self._unicast(servos, request, lambda s: (Fault.DATA_RANGE, b""), status)
            return self._unicast(servos, request, lambda s: (s.factory_reset(option), b""),
                                 status, reply_first=True)
        return self._unicast(servos, request, lambda s: _dynamixel2_execute(s, inst, params),
                             status)

    def _dynamixel2_group_read(self, inst: int, params: bytes) -> list[Reply]:
        if inst in (dynamixel2.SYNC_READ, dynamixel2.FAST_SYNC_READ):
            if len(params) < 5:
                return []
            address, length = _le(params[0:2]), _le(params[2:4])
            requests = [(servo_id, address, length) for servo_id in params[4:]]
        else:
            requests = [(params[i], _le(params[i + 1 : i + 3]), _le(params[i + 3 : i + 5]))
                        for i in range(0, len(params) - 4, 5)]
        answers = self._chain("dynamixel2", requests)
        if inst in (dynamixel2.SYNC_READ, dynamixel2.BULK_READ):
            return [Reply(s.servo_id, dynamixel2.status_packet(s.servo_id, s.status_error(f), data),
                          s.return_delay_s) for s, f, data in answers]
        if not answers:
            return []
        # A servo that cannot read what is asked sends its error with no data.
        parts = [(s.status_error(f), s.servo_id, data.ljust(length, b"\0") if data else b"")
                 for (s, f, data), (_, _, length) in zip(answers, requests, strict=False)]
        parts += [(0, servo_id, bytes(length if length <= dynamixel2.MAX_LENGTH else 0))
                  for servo_id, _, length in requests[len(answers):]]
        if sum(len(data) + 4 for _, _, data in parts) >= 0xFFFF:
            return []  # no Length field can announce it: the servos stay silent
        frame = dynamixel2.fast_status_packet(parts)
        # Each servo sends its own part (header + instruction come with the first); the
        # first silent one leaves the packet unfinished.
        sent = 8 + sum(len(data) + 4 for _, _, data in parts[: len(answers)])
        return [Reply(BROADCAST_ID, frame[:sent], answers[0][0].return_delay_s)]

    def _dynamixel2_bulk_write(self, params: bytes) -> None:
        i = 0
        while i + 5 <= len(params):
            servo_id, address, length = params[i], _le(params[i + 1 : i + 3]), _le(
                params[i + 3 : i + 5])
            data = params[i + 5 : i + 5 + length]
            if len(data) < length:
                return
            for servo in self._addressed("dynamixel2", servo_id):
                servo.write(address, data)
            i += 5 + length

    def _sync_write(self, family: Family, params: bytes, field: int) -> None:
        """Sync Write: address and length (``field`` bytes each), then {id, data} blocks."""
        if len(params) < 2 * field:
            return
        address = _le(params[:field])
        length = _le(params[field : 2 * field])
        body = params[2 * field :]
        by_id = self._by_id(family)
        for i in range(0, len(body) - length, length + 1):
            for servo in by_id.get(body[i], ()):
                servo.write(address, body[i + 1 : i + 1 + length])

    # ---- Protocol 1.0 and Feetech ---------------------------------------------------------

    def _dispatch_p1(self, packet: Packet) -> list[Reply]:
        inst, params, target = packet.instruction, packet.params, packet.servo_id
        request = _P1_REQUEST.get(inst, "other")
        status = dynamixel1.packet
        if not packet.intact:  # only Dynamixel answers a bad checksum (error bit 4)
            dynamixel = [s for s in self._addressed("p1", target)
                         if s.model.protocol == "dynamixel1"]
            return [] if target == BROADCAST_ID else self._unicast(
                dynamixel, request, lambda s: (Fault.CRC, b""), status)
        if target != BROADCAST_ID:
            servos = self._addressed("p1", target)
            if inst == dynamixel1.RESET:
                return self._unicast(servos, request, lambda s: (s.factory_reset(), b""),
                                     status, reply_first=True)
            return self._unicast(servos, request, lambda s: _p1_execute(s, inst, params), status)
        if inst == dynamixel1.PING:  # Feetech servos answer a broadcast ping in ID order
            ordered = sorted((s for s in self._listeners("p1") if s.model.protocol != "dynamixel1"),
                             key=lambda s: s.servo_id)
            return self._unicast(ordered, "ping", lambda s: (Fault.OK, b""), status)
        if inst == feetech.SYNC_READ and len(params) >= 2:
            requests = [(servo_id, params[0], params[1]) for servo_id in params[2:]]
            return self._p1_replies(self._chain("p1", requests), "feetech")
        if inst == dynamixel1.BULK_READ and params[:1] == b"\x00":
            requests = [(params[i + 1], params[i + 2], params[i]) for i in
                        range(1, len(params) - 2, 3)]
            return self._p1_replies(self._chain("p1", requests), "dynamixel1")
        if inst == dynamixel1.SYNC_WRITE:
            self._sync_write("p1", params, 1)
        elif inst != dynamixel1.READ:
            for servo in self._listeners("p1"):
                _p1_execute(servo, inst, params)
        return []

    @staticmethod
    def _p1_replies(answers: list[tuple[SimServo, Fault, bytes]],
                    kind: Literal["dynamixel1", "feetech"]) -> list[Reply]:
        """Status replies of a Sync/Bulk Read chain; only ``kind`` servos take part in it."""
        replies: list[Reply] = []
        for servo, fault, data in answers:
            if (servo.model.protocol == "dynamixel1") != (kind == "dynamixel1"):
                break
            frame = dynamixel1.packet(servo.servo_id, servo.status_error(fault), data)
            replies.append(Reply(servo.servo_id, frame, servo.return_delay_s))
        return replies


def _reboot(servo: SimServo) -> tuple[Fault, bytes]:
    servo.reboot()
    return Fault.OK, b""


def _le(data: bytes) -> int:
    return int.from_bytes(data, "little")


def _dynamixel2_execute(servo: SimServo, inst: int, params: bytes) -> tuple[Fault, bytes]:
    """One Protocol 2.0 instruction on one servo (reboot and reset are handled by the bus)."""
    if inst == dynamixel2.PING:
        model = servo.model
        return Fault.OK, model.model_number.to_bytes(2, "little") + bytes(
            [model.firmware_version])
    if inst == dynamixel2.READ:
        if len(params) != 4:
            return Fault.DATA_LENGTH, b""
        return servo.read(_le(params[:2]), _le(params[2:]))
    if inst in (dynamixel2.WRITE, dynamixel2.REG_WRITE):
        if len(params) < 3:
            return Fault.DATA_LENGTH, b""
        write = servo.write if inst == dynamixel2.WRITE else servo.reg_write
        return write(_le(params[:2]), params[2:]), b""
    if inst == dynamixel2.ACTION:
        return servo.action(), b""
    if inst == dynamixel2.CLEAR:
        return servo.clear(params), b""
    return Fault.INSTRUCTION, b""


def _p1_execute(servo: SimServo, inst: int, params: bytes) -> tuple[Fault, bytes]:
    """One Protocol 1.0 / Feetech instruction on one servo (1-byte addresses and lengths)."""
    if inst == dynamixel1.PING:
        return Fault.OK, b""
    if inst == dynamixel1.READ:
        if len(params) != 2:
            return Fault.DATA_LENGTH, b""
        return servo.read(params[0], params[1])
    if inst in (dynamixel1.WRITE, dynamixel1.REG_WRITE):
        if len(params) < 2:
            return Fault.DATA_LENGTH, b""
        write = servo.write if inst == dynamixel1.WRITE else servo.reg_write
        return write(params[0], params[1:]), b""
    if inst == dynamixel1.ACTION:
        return servo.action(), b""
    return Fault.INSTRUCTION, b""
