"""``gimbalctl sim base``: a moving base for a running serve, fed as the API's attitude feed.

It samples a motion (a wobble, a bank, a step, a turn: gimbalctl.motion.base_motions) at
the feed's rate and posts each sample to the serve that holds the port (POST /api/base),
``--delay`` late as an autopilot's estimate comes, the delay declared or not, so the
stabiliser can be watched (``status --watch``, the panel) with no vehicle.  With
``--mavlink CONN`` it is the autopilot instead: HEARTBEAT and AUTOPILOT_STATE_FOR_GIMBAL_DEVICE
(system 1, component 1) on a pymavlink connection, to a serve's ``--mavlink``.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from typing import TYPE_CHECKING

import click

from gimbalctl.cli.params import Number, json_option
from gimbalctl.cli.session import Session, emit_json, fail, pass_session

if TYPE_CHECKING:
    from gimbalctl.orientation.quaternion import Quaternion

MAX_FEED_HZ = 200.0


@click.command("base")
@click.option("--wobble", "wobbles", multiple=True, metavar="AXIS=DEG,HZ",
              help="Roll or pitch wobbling ±DEG at HZ (again for the other axis).")
@click.option("--bank", "banks", multiple=True, metavar="AXIS=DEG",
              help="Roll or pitch held at DEG (a bank; with --turn, a banked turn).")
@click.option("--step", "steps", multiple=True, metavar="AXIS=DEG@S",
              help="Roll or pitch stepping by DEG at S seconds.")
@click.option("--turn", type=Number(-3600.0, 3600.0), default=0.0, metavar="DPS",
              help="Yaw turning at DPS °/s (+ to the left). Default 0.")
@click.option("--feed-hz", type=Number(1.0, MAX_FEED_HZ), default=50.0, metavar="HZ",
              help="Samples a second. Default 50.")
@click.option("--delay", type=Number(0.0, 1.0), default=0.0, metavar="S",
              help="Each sample is of the base S seconds before it is sent. Default 0.")
@click.option("--undeclared", is_flag=True,
              help="Do not declare the delay (the serve stamps samples on arrival).")
@click.option("--duration", type=Number(0.0, 86400.0, positive=True), default=None,
              metavar="S", help="Stop after S seconds. Default: until Ctrl-C.")
@click.option("--mavlink", "connection", metavar="CONN",
              help="Send it as the autopilot would, on this pymavlink connection (to a "
                   "serve's --mavlink), instead of to the serve's API.")
@json_option
@pass_session
def sim_base(session: Session, wobbles: tuple[str, ...], banks: tuple[str, ...],
             steps: tuple[str, ...], turn: float, feed_hz: float, delay: float,
             undeclared: bool, duration: float | None, connection: str | None,
             as_json: bool) -> None:
    """Feed a running serve the attitude of a moving base (e.g. --wobble roll=10,1.0)."""
    from gimbalctl.motion.base_motions import parse_motion

    try:
        motion = parse_motion(wobbles, banks, steps, turn)
    except ValueError as exc:
        fail(str(exc))
    send = (_to_api(session) if connection is None else _as_autopilot(connection))
    declared = 0.0 if undeclared else delay
    t0 = due = time.monotonic()
    sent = 0
    try:
        while duration is None or time.monotonic() - t0 < duration:
            send(motion.at(time.monotonic() - t0 - delay), declared)
            sent += 1
            due += 1.0 / feed_hz
            time.sleep(max(0.0, due - time.monotonic()))
    finally:
        seconds = time.monotonic() - t0
        if as_json:
            emit_json({"fed": sent, "seconds": round(seconds, 3)})
        else:
            click.echo(f"fed {sent} samples of the base's attitude in {seconds:.1f} s")


def _to_api(session: Session) -> Callable[[Quaternion, float], None]:
    """What posts a sample to the serve that holds the session's port."""
    from gimbalctl.serve.client import ServeClient
    from gimbalctl.serve.locate import find_serve

    port = session.config().bus.port
    running = find_serve(port)
    if running is None:
        fail(f"no serve holds {port}: start `gimbalctl serve` first (the attitude goes to "
             "its API)")
    client = ServeClient(running)

    def send(q: Quaternion, delay: float) -> None:
        client.request("POST", "/api/base", {"quat": list(q.as_wxyz()), "delay": delay})
    return send


def _as_autopilot(connection: str) -> Callable[[Quaternion, float], None]:
    """What sends a sample as the autopilot's AUTOPILOT_STATE_FOR_GIMBAL_DEVICE (a good
    attitude estimate, its delay declared), with a HEARTBEAT a second."""
    from gimbalctl.serve.frames import ESTIMATOR_ATTITUDE, relabel

    try:
        from gimbalctl.serve.mavlink import ML, connect
    except ImportError:
        fail("sim base --mavlink needs pymavlink: install the serve extra, "
             "pip install 'gimbalctl[serve]'")
    try:
        link = connect(connection, 1, 1)
    except Exception as exc:  # pymavlink's own words: a bad string, a port in use
        fail(f"--mavlink {connection}: {exc}")
    beat = [0.0]

    def send(q: Quaternion, delay: float) -> None:
        now = time.monotonic()
        if now - beat[0] >= 1.0:
            link.mav.heartbeat_send(ML.MAV_TYPE_QUADROTOR, ML.MAV_AUTOPILOT_GENERIC, 0, 0,
                                    ML.MAV_STATE_ACTIVE)
            beat[0] = now
        nan = math.nan
        link.mav.autopilot_state_for_gimbal_device_send(
            0, 0, int(now * 1e6), list(relabel(q).as_wxyz()), round(delay * 1e6), nan, nan,
            nan, 0, nan, ESTIMATOR_ATTITUDE, 0)
    return send
