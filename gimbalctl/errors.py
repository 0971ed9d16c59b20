"""The error tree: one base class, each subclass also the matching built-in.

Callers can catch everything gimbalctl raises with ``GimbalError``, or use the
built-in they already know (``ValueError``, ``TimeoutError``).  The CLI maps
each class to an exit code (see ``EXIT_CODES``).
"""

from __future__ import annotations


class GimbalError(Exception):
    """Base of every error gimbalctl raises on purpose."""


class ConfigError(GimbalError, ValueError):
    """A config file or value is missing, malformed or inconsistent."""


class UnreachableError(GimbalError, ValueError):
    """A target orientation or joint angle lies outside the joint limits.

    Raised before anything is written to a servo.
    """

    def __init__(self, message: str, axis: str = "", angle_deg: float = 0.0,
                 limit_deg: float = 0.0) -> None:
        super().__init__(message)
        self.axis = axis
        self.angle_deg = angle_deg
        self.limit_deg = limit_deg

    def __reduce__(self) -> tuple[type[UnreachableError], tuple[str, str, float, float]]:
        """Pickled whole (a plan made in another process may raise it)."""
        return type(self), (str(self), self.axis, self.angle_deg, self.limit_deg)


class MotionError(GimbalError, ValueError):
    """A move cannot be made as asked (say, in less time than the joint limits allow)."""


class StreamStoppedError(GimbalError):
    """A stop ended the stream of setpoints this one belongs to: a stop is not undone by
    the next setpoint of a stream begun before it; a new stream is followed."""


class MoveTimeoutError(GimbalError, TimeoutError):
    """The servos did not reach a move's goal within the move timeout."""


class BusError(GimbalError):
    """The serial bus or a servo on it misbehaved."""


class PortError(BusError, ConnectionError):
    """The port could not be opened (missing device, busy, bad URL)."""


class BusTimeoutError(BusError, TimeoutError):
    """A servo did not answer in time."""

    def __init__(self, message: str, servo_id: int | None = None, axis: str = "") -> None:
        super().__init__(message)
        self.servo_id = servo_id
        self.axis = axis


class ServoFaultError(BusError):
    """A servo reported a hardware fault or an error status.

    ``bits`` holds the decoded names (``("overload",)``), ``code`` the raw byte.
    """

    def __init__(self, message: str, servo_id: int | None = None, axis: str = "",
                 bits: tuple[str, ...] = (), code: int = 0) -> None:
        super().__init__(message)
        self.servo_id = servo_id
        self.axis = axis
        self.bits = bits
        self.code = code


class Terminated(KeyboardInterrupt):
    """A termination signal (SIGTERM, SIGHUP): handled like Ctrl-C, a controlled stop
    first; the command then exits with 128 + the signal's number."""

    def __init__(self, signum: int, name: str) -> None:
        super().__init__(name)
        self.signum = signum
        self.name = name
