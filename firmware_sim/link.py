"""The link between a host's serial port and a SimBus, shared by every transport.

Host bytes go to ``SimBus.feed``; the replies are put on a simulated wire and become readable
when their last bit would have arrived: 10 bits per byte at the line baud, after the
instruction itself, plus each reply's Return Delay Time, the replies of one chain back to back
(``timing=False`` delivers them at once). Fault injection acts on the replies, physics is
advanced to the clock's time before every instruction (in closed form, so this costs the same
after a second or a month of motion), and every frame goes to the bus log stamped with the
wall-clock time it is on the wire: tx when the host's bytes go out, rx when the reply starts.
A host that stops sending for longer than the inter-byte timeout leaves the servos waiting
for a new header, so a truncated frame does not swallow the next one.

With a stepped clock, a read that finds nothing arrived while bytes are still on the wire moves
the clock to their arrival: the host would have waited for them, and a test need not.
"""

from __future__ import annotations

import math
import threading
import time
from collections import deque
from dataclasses import dataclass
from typing import TYPE_CHECKING

from firmware_sim.buslog import BusLog
from firmware_sim.clock import SimBusClock
from firmware_sim.faults import NO_FAULTS, FaultInjector, FaultPlan

if TYPE_CHECKING:
    from firmware_sim.bus import SimBus

BITS_PER_BYTE = 10  # start bit, 8 data bits, stop bit
INTER_BYTE_TIMEOUT_S = 0.0015  # a longer gap ends a partial frame (e-Manual "Byte to Byte Time")


@dataclass
class _OnWire:
    """A reply frame in flight: its first bit leaves at ``start``."""

    start: float
    data: bytes
    byte_time: float

    def arrived(self, now: float) -> int:
        """How many of its bytes have fully arrived by ``now``."""
        if self.byte_time == 0.0:
            return len(self.data) if now >= self.start else 0
        # A millionth of a byte of slack: clock times far from zero carry rounding errors.
        return min(len(self.data), max(0, math.floor((now - self.start) / self.byte_time + 1e-6)))

    @property
    def end(self) -> float:
        return self.start + len(self.data) * self.byte_time


class Link:
    """A SimBus behind a byte stream: ``write`` host bytes, ``read`` what has arrived."""

    def __init__(
        self,
        bus: SimBus,
        clock: SimBusClock,
        *,
        timing: bool = True,
        faults: FaultPlan = NO_FAULTS,
        log: BusLog | None = None,
    ) -> None:
        self.bus = bus
        self.clock = clock
        self.timing = timing
        self.log = log
        faults.check(bus)
        self._faults = FaultInjector(faults, bus)
        self._opened = clock.now()
        self._physics_t = self._opened
        self._host_done = self._opened  # when the host's last byte was on the wire
        self._wire: deque[_OnWire] = deque()
        self._received = bytearray()
        self._lock = threading.RLock()

    def byte_time(self) -> float:
        """Seconds one byte takes on the line at the bus's baud (0 with timing off)."""
        return BITS_PER_BYTE / self.bus.baudrate if self.timing else 0.0

    def settle(self) -> None:
        """Run physics and timed faults up to the clock's time."""
        with self._lock:
            now = self.clock.now()
            for fault in self._faults.due(now - self._opened):
                self._advance_physics(self._opened + fault.at)
                servo = self.bus.servo(fault.servo_id)
                if servo is not None:
                    fault.fire(servo, time.time() + self._opened + fault.at - now)
            self._advance_physics(now)

    def _advance_physics(self, t: float) -> None:
        if t > self._physics_t:
            self.bus.advance(t - self._physics_t)
            self._physics_t = t

    def write(self, data: bytes) -> None:
        """Host bytes onto the bus; the servos' replies go on the wire.

        The line is half-duplex: what is left of replies still on the wire is garbled by the
        host talking over it and never arrives.  The host's bytes leave in order: bytes
        written while its previous ones are still going out follow them on the line, as
        from a UART's transmit buffer.
        """
        wall = time.time()
        with self._lock:
            now = self.clock.now()
            self.settle()
            self._collect()
            self._wire.clear()
            sent = max(now, self._host_done)  # when the first of these bytes goes out
            if self.log:
                self.log.frame("tx", data, at=wall + sent - now)
            if now - self._host_done > INTER_BYTE_TIMEOUT_S:
                self.bus.line_idle()
            replies = self.bus.feed(bytes(data))
            byte_time = self.byte_time()
            self._host_done = sent + len(data) * byte_time
            t = self._host_done + self._faults.plan.delay_s
            for reply in replies:
                fate = self._faults.on_reply(reply.frame)
                start = t + (reply.delay_s if self.timing else 0.0)
                if self.log:
                    self.log.frame("rx", fate.frame or reply.frame, fault=fate.note,
                                   at=wall + start - now)
                if fate.frame is None:
                    continue
                frame = _OnWire(start, fate.frame, byte_time)
                self._wire.append(frame)
                t = frame.end

    def _collect(self) -> None:
        now = self.clock.now()
        while self._wire:
            frame = self._wire[0]
            n = frame.arrived(now)
            if n == 0:
                return
            self._received += frame.data[:n]
            if n < len(frame.data):
                frame.data = frame.data[n:]
                frame.start += n * frame.byte_time
                return
            self._wire.popleft()

    def _available(self) -> int:
        """Bytes ready to read; on a stepped clock, wait (instantly) for the next frame."""
        self._collect()
        if not self._received and self._wire and self.clock.jump_to(self._wire[0].end):
            self._collect()
        return len(self._received)

    @property
    def in_waiting(self) -> int:
        with self._lock:
            return self._available()

    def read(self, size: int) -> bytes:
        """Up to ``size`` bytes that have arrived; never blocks."""
        with self._lock:
            self._available()
            data = bytes(self._received[:size])
            del self._received[:size]
            return data

    def reset_input(self) -> None:
        """Drop what has arrived; bytes still on the wire arrive later, as on a real line."""
        with self._lock:
            self._collect()
            self._received.clear()

    def next_arrival(self) -> float | None:
        """Clock time by which the next reply frame has fully arrived (now, if unread bytes
        are waiting), or None if the wire is idle. A server that delivers whole frames then
        wakes once per frame rather than once per byte."""
        with self._lock:
            if self._received:
                return self.clock.now()
            if not self._wire:
                return None
            return self._wire[0].end

    def snapshot(self) -> tuple[int, dict[str, object]]:
        """The bus's change count and state, physics brought up to date (for saving)."""
        with self._lock:
            self.settle()
            return self.bus.changes, self.bus.to_state()

    def close(self) -> None:
        """Bring physics up to date and close the log."""
        with self._lock:
            self.settle()
            if self.log:
                self.log.close()
                self.log = None
