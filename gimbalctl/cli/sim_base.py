"""``gimbalctl sim base``: a moving base for a running serve, fed as the API's attitude feed.

It samples a motion (a wobble, a bank, a step, a turn: gimbalctl.motion.base_motions) at
the feed's rate and posts each sample to the serve that holds the port (POST /api/base),
``--delay`` late as an autopilot's estimate comes, the delay declared or not, so the
stabiliser can be watched (``status --watch``, the panel) with no vehicle.
"""

from __future__ import annotations

import time

import click

from gimbalctl.cli.params import Number, json_option
from gimbalctl.cli.session import Session, emit_json, fail, pass_session

MAX_FEED_HZ = 200.0


@click.command("base")
@click.option("--wobble", "wobbles", multiple=True, metavar="AXIS=DEG,HZ",
              help="roll or pitch wobbling ±DEG at HZ (again for the other axis).")
@click.option("--bank", "banks", multiple=True, metavar="AXIS=DEG",
              help="roll or pitch held at DEG (a bank; with --turn, a banked turn).")
@click.option("--step", "steps", multiple=True, metavar="AXIS=DEG@S",
              help="roll or pitch stepping by DEG at S seconds.")
@click.option("--turn", type=Number(-3600.0, 3600.0), default=0.0, metavar="DPS",
              help="Yaw turning at DPS °/s (+ to the left). Default 0.")
@click.option("--feed-hz", type=Number(1.0, MAX_FEED_HZ), default=50.0, metavar="HZ",
              help="Samples a second. Default 50.")
@click.option("--delay", type=Number(0.0, 1.0), default=0.0, metavar="S",
              help="Each sample is of this long before it is sent. Default 0.")
@click.option("--undeclared", is_flag=True,
              help="Do not declare the delay (the serve stamps samples on arrival).")
@click.option("--duration", type=Number(0.0, 86400.0, positive=True), default=None,
              metavar="S", help="Stop after S seconds. Default: until Ctrl-C.")
@json_option
@pass_session
def sim_base(session: Session, wobbles: tuple[str, ...], banks: tuple[str, ...],
             steps: tuple[str, ...], turn: float, feed_hz: float, delay: float,
             undeclared: bool, duration: float | None, as_json: bool) -> None:
    """Feed a running serve the attitude of a moving base (e.g. --wobble roll=10,1.0)."""
    from gimbalctl.motion.base_motions import parse_motion
    from gimbalctl.serve.client import ServeClient
    from gimbalctl.serve.locate import find_serve

    try:
        motion = parse_motion(wobbles, banks, steps, turn)
    except ValueError as exc:
        fail(str(exc))
    port = session.config().bus.port
    running = find_serve(port)
    if running is None:
        fail(f"no serve holds {port}: start `gimbalctl serve` first (the attitude goes to "
             "its API)")
    client = ServeClient(running)
    declared = 0.0 if undeclared else delay
    t0 = due = time.monotonic()
    sent = 0
    try:
        while duration is None or time.monotonic() - t0 < duration:
            q = motion.at(time.monotonic() - t0 - delay)
            client.request("POST", "/api/base", {"quat": list(q.as_wxyz()), "delay": declared})
            sent += 1
            due += 1.0 / feed_hz
            time.sleep(max(0.0, due - time.monotonic()))
    finally:
        seconds = time.monotonic() - t0
        if as_json:
            emit_json({"fed": sent, "seconds": round(seconds, 3)})
        else:
            click.echo(f"fed {sent} samples of the base's attitude in {seconds:.1f} s")
