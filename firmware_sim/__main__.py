"""``python -m firmware_sim``: serve a simulated bus on a pty or TCP, or manage ``sim://`` state.

    python -m firmware_sim --config FILE (--pty | --listen 127.0.0.1:PORT) [--log FILE]
                           [--timing wire|none]
    python -m firmware_sim reset [--forget] NAME
    python -m firmware_sim status [--json] NAME

Serving prints the port alone as its first stdout line (the pty path, or a socket:// URL) and
runs until SIGINT or SIGTERM, then exits 0. The servos are the config's axes at its baud.
Errors are one line on stderr: exit 2 for bad input (a bad name, a corrupt state), 3 when
the bus is held by another process. On a pty, the first time the host discards its output
after writing (tcflush(TCOFLUSH), as pypot does before every packet) a one-line warning on
stderr says that this can lose writes on a pty and to serve with --listen instead.
"""

from __future__ import annotations

import argparse
import json
import signal
import sys
from types import FrameType

from firmware_sim import rig, state
from firmware_sim.bus import SimBus
from firmware_sim.buslog import BusLog
from firmware_sim.clock import WallClock
from firmware_sim.link import Link
from firmware_sim.pty import PtyServer
from firmware_sim.server import StreamServer
from firmware_sim.tcp import TcpServer


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="python -m firmware_sim", description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--config", help="gimbalctl config TOML: the servos to simulate")
    where = parser.add_mutually_exclusive_group()
    where.add_argument("--pty", action="store_true",
                       help="serve on a new pseudo-terminal (a host that flushes its output right "
                            "after writing, as pypot does, can lose writes: use --listen)")
    where.add_argument("--listen", metavar="[HOST:]PORT",
                       help="serve on TCP, for a socket:// URL (HOST defaults to 127.0.0.1)")
    parser.add_argument("--log", metavar="FILE", help="append the bus log (JSON lines)")
    parser.add_argument("--timing", choices=("wire", "none"), default="wire",
                        help="pace replies at the baud plus Return Delay Time (default: wire)")
    commands = parser.add_subparsers(dest="command")
    reset = commands.add_parser("reset", help="power-cycle the servos of sim://NAME")
    reset.add_argument("name")
    reset.add_argument("--forget", action="store_true",
                       help="delete the saved state instead: the next open starts anew")
    status = commands.add_parser("status", help="show the servos of sim://NAME")
    status.add_argument("name")
    status.add_argument("--json", action="store_true", help="print JSON")
    return parser


def _listen_address(text: str) -> tuple[str, int]:
    """``HOST:PORT``, or ``PORT`` alone on 127.0.0.1."""
    host, _, port = text.rpartition(":")
    if not (port.isdigit() and int(port) < 65536):
        raise ValueError(f"--listen {text}: expected [HOST:]PORT")
    return host or "127.0.0.1", int(port)


OUTPUT_FLUSH_WARNING = (
    "firmware_sim: warning: the host discards its output after writing (tcflush TCOFLUSH); "
    "on a pty that can lose the bytes it wrote just before (on a USB adapter they are already "
    "on the wire): serve with --listen 127.0.0.1:PORT and open the socket:// URL instead")


def _warn_of_flushes(server: PtyServer) -> None:
    """Say on stderr, at the host's first output flush after writing, that a pty can lose
    writes to such flushes."""
    if server.output_flushes == 1:
        print(OUTPUT_FLUSH_WARNING, file=sys.stderr, flush=True)


def serve(args: argparse.Namespace) -> int:
    """Serve the config's servos until SIGINT or SIGTERM."""
    servos, baudrate = rig.rig_from_config(args.config)
    log = BusLog(args.log) if args.log else None
    link = Link(SimBus(servos, baudrate=baudrate), WallClock(), timing=args.timing == "wire",
                log=log)
    server: StreamServer
    if args.pty:
        pty_server = PtyServer(link, on_output_flush=lambda: _warn_of_flushes(pty_server))
        server, port = pty_server, pty_server.path
    else:
        tcp_server = TcpServer(link, *_listen_address(args.listen))
        server, port = tcp_server, tcp_server.url

    def stop(signum: int, frame: FrameType | None) -> None:
        server.request_stop()

    signal.signal(signal.SIGINT, stop)
    signal.signal(signal.SIGTERM, stop)
    print(port, flush=True)
    server.serve_forever()
    return 0


def _print_status(report: state.BusStatus, as_json: bool) -> None:
    if as_json:
        print(json.dumps(report))
    elif not report["saved"]:
        print(f"sim://{report['name']}: no saved state (the next open builds a new rig)")
    else:
        print(f"sim://{report['name']} ({report['state_file']})")
        for s in report["servos"]:
            torque = "on" if s["torque"] else "off"
            power = "" if s["powered"] else "  unpowered"
            print(f"  id {s['id']:3}  {s['model']:<11} {s['baudrate']:>8} bps  torque {torque:<3}"
                  f"  position {s['position']:>6}  goal {s['goal']:>6}{power}")


def main(argv: list[str] | None = None) -> int:
    parser = _parser()
    args = parser.parse_args(argv)
    try:
        if args.command == "reset":
            found = state.reset(args.name, forget=args.forget)
            if args.forget:
                done = ("saved state deleted; the next open builds its servos anew" if found
                        else "no saved state (the next open builds its servos anew)")
            else:
                done = "servos power-cycled" if found else "no saved state"
            print(f"sim://{args.name}: {done}")
            return 0
        if args.command == "status":
            _print_status(state.status(args.name), args.json)
            return 0
        if not args.config or not (args.pty or args.listen):
            parser.error("serving needs --config FILE and one of --pty, --listen HOST:PORT")
        return serve(args)
    except state.PortBusyError as e:
        print(f"firmware_sim: {e}", file=sys.stderr)
        return 3
    except (OSError, ValueError) as e:
        print(f"firmware_sim: {e}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
