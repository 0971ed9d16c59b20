"""Start-up: ``--help`` is printed without click, and with click lists the commands without
importing them; each command imports only what it uses, and neither the stored help nor the
command list nor the stored built-in config can drift from what they are made from.

``python -m tests.gimbalctl.test_cli_startup`` writes gimbalctl/cli/help_text.py and
gimbalctl/config/builtin_data.py anew.
"""

from __future__ import annotations

import copy
import importlib
import os
import pkgutil
import pprint
import subprocess
import sys
import tomllib
from collections.abc import Callable
from pathlib import Path

import click
import pytest

import gimbalctl.cli
from gimbalctl.cli import help_text
from gimbalctl.cli.app import cli
from gimbalctl.cli.lean import help_width
from gimbalctl.config import builtin_data
from gimbalctl.config.source import builtin_text

from . import cli_runner

ROOT = Path(__file__).resolve().parents[2]


def stderr_of(code: str, *args: str, columns: str | None = None) -> str:
    """What ``python -c CODE ARGS`` (with no GIMBALCTL_ settings, and COLUMNS set to
    ``columns`` if given) wrote on stderr, after checking that it succeeded."""
    env = {k: v for k, v in os.environ.items() if not k.startswith("GIMBALCTL_")}
    if columns is not None:
        env["COLUMNS"] = columns
    done = subprocess.run([sys.executable, "-c", code, *args], capture_output=True, text=True,
                          env=env, timeout=120)
    assert done.returncode == 0, done.stderr[-2000:]
    return done.stderr


def imported(*args: str, columns: str | None = None) -> set[str]:
    """Every module a ``gimbalctl ARGS`` run had imported when it exited."""
    code = ("import atexit, sys; "
            "atexit.register(lambda: sys.stderr.write('\\n'.join(['MODULES', *sys.modules]))); "
            "from gimbalctl.cli import main; main(sys.argv[1:])")
    return set(stderr_of(code, *args, columns=columns).split("MODULES\n", 1)[1].splitlines())


def command_modules() -> dict[str, click.Command]:
    """Every command the cli package's modules hold in their COMMANDS, by name."""
    found: dict[str, click.Command] = {}
    for info in pkgutil.iter_modules(gimbalctl.cli.__path__):
        module = importlib.import_module(f"gimbalctl.cli.{info.name}")
        for command in getattr(module, "COMMANDS", ()):
            assert command.name not in found, f"{command.name} is defined twice"
            found[command.name] = command
    return found


def test_the_command_table_names_every_command_and_where_it_is() -> None:
    commands = command_modules()
    ctx = click.Context(cli)
    assert cli.list_commands(ctx) == sorted(commands)
    for name, command in commands.items():
        assert cli.get_command(ctx, name) is command


@pytest.mark.parametrize("width", [50, 80, 120, 200])
def test_the_help_lists_each_command_as_its_own_help_says(width: int) -> None:
    """The same text click writes for a group that holds the real commands, each listed
    with the whole first paragraph of its help (wrapped, never cut short)."""
    eager = click.Group(cli.name, params=cli.params, help=cli.help, epilog=cli.epilog,
                        context_settings=cli.context_settings)
    for command in command_modules().values():
        listed = copy.copy(command)
        listed.short_help = (command.help or "").split("\n\n")[0]
        eager.add_command(listed)
    def context(group: click.Group) -> click.Context:
        return click.Context(group, info_name="gimbalctl", terminal_width=width,
                             max_content_width=width, **cli.context_settings)

    shown = cli.get_help(context(cli))
    assert shown == eager.get_help(context(eager))
    assert "-h, --help" in shown
    assert "Commands:" in shown and "  status " in shown


def test_a_mistyped_command_is_matched_against_every_command() -> None:
    done = cli_runner.cli("sta")
    assert done.returncode == 2
    assert done.stderr.strip() == ("gimbalctl: error: No such command 'sta'. Did you mean "
                                   "'status'? (try: gimbalctl --help)")


HELP_NEEDS_NONE_OF = {
    "logging", "json", "serial", "dynamixel_sdk", "scservo_sdk", "ruckig", "firmware_sim",
    "aiohttp", "tomlkit", "pymavlink", "numpy", "matplotlib", "tomllib", "socket",
    "gimbalctl.config.rig", "gimbalctl.gimbal", "gimbalctl.control.loop", "gimbalctl.cli.session",
    # click sizes help with shutil, which imports bz2, lzma and zlib; the signal handlers
    # are for commands
    "shutil", "bz2", "lzma", "zlib", "signal",
}


HELP_TEXT_DOC = '''"""``gimbalctl --help`` as click writes it WIDTH columns wide, for the lean path
(``lean``) to print without importing click.  Generated from click's own rendering; a test
fails when the two differ (tests/gimbalctl/test_cli_startup.py, which writes it anew).
"""
'''


def help_text_source() -> str:
    """gimbalctl/cli/help_text.py as it must read: the help click writes now, at the width
    the lean path prints it for."""
    width = help_text.WIDTH
    context = click.Context(cli, info_name="gimbalctl", terminal_width=width,
                            **cli.context_settings)
    lines = (cli.get_help(context) + "\n").splitlines(keepends=True)
    body = "\n".join(f"    {line!r}" for line in lines)
    return f"{HELP_TEXT_DOC}\nWIDTH = {width}\nTEXT = (\n{body}\n)\n"


BUILTIN_DATA_DOC = '''"""builtin.toml as tomllib reads it, so that the built-in config needs no
TOML parser at start-up (``config.rig.default_config``, ``cli.lean``).  Generated; a test
fails when the two differ (tests/gimbalctl/test_cli_startup.py, which writes it anew).
"""
'''


def builtin_data_source() -> str:
    """gimbalctl/config/builtin_data.py as it must read: builtin.toml's tables now."""
    lines = pprint.pformat(tomllib.loads(builtin_text()), width=88, sort_dicts=False)
    body = "\n           ".join(lines.splitlines())
    return (f"{BUILTIN_DATA_DOC}\n\ndef builtin_data() -> dict[str, object]:\n"
            f'    """builtin.toml\'s tables, made anew for each call."""\n    return {body}\n')


@pytest.mark.parametrize(("module", "source", "what"), [
    (help_text, help_text_source, "gimbalctl --help"),
    (builtin_data, builtin_data_source, "builtin.toml")])
def test_the_stored_help_and_built_in_config_are_what_they_are_made_from(
        module: object, source: Callable[[], str], what: str) -> None:
    path = Path(getattr(module, "__file__", ""))
    assert path.read_text(encoding="utf-8") == source(), (
        f"{what} has changed: python -m tests.gimbalctl.test_cli_startup writes {path.name} "
        "anew")


@pytest.mark.parametrize("args", [(), ("--help",), ("-h",)])
@pytest.mark.parametrize("columns", ["80", "200"])
def test_the_top_level_help_is_printed_without_click(args: tuple[str, ...],
                                                     columns: str) -> None:
    """gimbalctl, --help and -h print the stored help, exit 0, and import no click, as wide
    as click would write it (anything but a terminal narrower than 80 columns)."""
    env = {**os.environ, "COLUMNS": columns}
    done = subprocess.run([sys.executable, "-m", "gimbalctl", *args], capture_output=True,
                          text=True, env=env, timeout=120)
    assert (done.returncode, done.stdout, done.stderr) == (0, help_text.TEXT, "")
    loaded = imported(*args, columns=columns)
    assert {"click", "gimbalctl.cli.app", "gimbalctl.config.source"} & loaded == set()


@pytest.mark.parametrize(("args", "columns"), [(("--help",), "60"),
                                               (("--port", "sim://help", "--help"), "80"),
                                               (("-h", "-h"), "80")])
def test_click_writes_any_other_help(args: tuple[str, ...], columns: str) -> None:
    """A narrower terminal, or any other word on the command line: click's own help."""
    assert "click" in imported(*args, columns=columns)


def test_help_imports_no_command_nor_what_the_commands_use() -> None:
    loaded = imported("--help", columns="60")  # (where click writes it)
    assert "click" in loaded and "gimbalctl.cli.app" in loaded
    assert loaded & HELP_NEEDS_NONE_OF == set()
    assert not {m for m in loaded if m.startswith("gimbalctl.cli.")} - {
        "gimbalctl.cli.app", "gimbalctl.cli.lazy", "gimbalctl.cli.exit_codes",
        "gimbalctl.cli.startup", "gimbalctl.cli.lean",  # (lean: is it a plain status?)
        "gimbalctl.cli.help_text"}


@pytest.mark.parametrize("columns", [None, "40", "60", "100", "0", "wide"])
def test_the_help_is_as_wide_as_click_would_make_it(monkeypatch: pytest.MonkeyPatch,
                                                    columns: str | None) -> None:
    import shutil

    if columns is None:
        monkeypatch.delenv("COLUMNS", raising=False)
    else:
        monkeypatch.setenv("COLUMNS", columns)
    assert help_width() == max(min(shutil.get_terminal_size().columns, 80) - 2, 50)


STATUS_NEEDS_NONE_OF = {
    # the logging package, the control loop, motion planning, recording, serve, other
    # protocols' SDKs
    "logging", "gimbalctl.control.loop", "gimbalctl.motion.braking", "gimbalctl.motion.tracking",
    "gimbalctl.motion.trajectory", "gimbalctl.orientation.targets", "gimbalctl.control.telemetry",
    "ruckig", "gimbalctl.motion.planning", "gimbalctl.motion.keyframes",
    "gimbalctl.orientation.frames",
    "statistics", "csv", "tempfile", "importlib.resources", "hashlib", "socket", "difflib",
    "tomllib",  # (the built-in config is stored as data)
    "scservo_sdk", "aiohttp", "pymavlink", "tomlkit", "gimbalctl.serve.server",
    "gimbalctl.cli.moves", "gimbalctl.cli.servo", "gimbalctl.cli.admin", "gimbalctl.serve.remote",
    "gimbalctl.cli.follow", "firmware_sim.pty", "firmware_sim.tcp", "firmware_sim.server",
}


def test_a_status_on_sim_imports_only_what_it_uses() -> None:
    loaded = imported("--port", "sim://startup?state=none", "status")
    assert {"dynamixel_sdk", "serial", "firmware_sim.urlhandler.protocol_sim",
            "gimbalctl.gimbal", "gimbalctl.mechanism.kinematics"} <= loaded
    assert loaded & STATUS_NEEDS_NONE_OF == set()


def test_a_one_shot_status_takes_the_lean_path_and_prints_as_the_full_one() -> None:
    """No click and no command table for a plain status; the same record either way, and
    an error (here the config's) still reported by the full path, in its words."""
    loaded = imported("--port", "sim://startup-lean?state=none", "status")
    assert {"click", "gimbalctl.cli.app", "gimbalctl.cli.inspect"} & loaded == set()
    full = ("import sys; from gimbalctl.cli.app import main; main(sys.argv[1:])")
    for words in (["status"], ["status", "--json"]):
        argv = ["--port", "sim://startup-lean?state=none", *words]
        lean = subprocess.run([sys.executable, "-m", "gimbalctl", *argv], capture_output=True,
                              text=True, check=True).stdout
        assert lean == subprocess.run([sys.executable, "-c", full, *argv], capture_output=True,
                                      text=True, check=True).stdout
    bad = subprocess.run([sys.executable, "-m", "gimbalctl", "--config", "/no/such.toml",
                          "status"], capture_output=True, text=True)
    assert bad.returncode == 2 and "/no/such.toml" in bad.stderr


def test_a_feetech_status_imports_the_feetech_sdk_alone() -> None:
    config = ROOT / "configs" / "sts3215-so100.toml"
    loaded = imported("--config", str(config), "--port", "sim://startup-sts?state=none",
                      "status")
    assert "scservo_sdk" in loaded and "dynamixel_sdk" not in loaded


def test_a_status_on_a_device_path_does_not_import_the_simulator() -> None:
    code = ("import sys; from gimbalctl.cli import main\n"
            "try: main(sys.argv[1:])\n"
            "finally: print(sorted(m for m in sys.modules if m.startswith('firmware_sim')))")
    done = subprocess.run([sys.executable, "-c", code, "--port", "/dev/null/none", "status"],
                          capture_output=True, text=True, timeout=60)
    assert done.returncode == 2 and "cannot open port /dev/null/none" in done.stderr
    assert done.stdout.strip() == "[]"


def test_debug_records_reach_logging_once_it_is_set_up(caplog: pytest.LogCaptureFixture) -> None:
    import logging

    from gimbalctl.config.rig import resolve_config

    with caplog.at_level(logging.DEBUG, logger="gimbalctl"):
        resolve_config(None, "sim://debuglog", environ={})
    (config, port) = [r for r in caplog.records if r.name == "gimbalctl.config.rig"]
    assert config.getMessage().startswith("config <built-in> (")
    assert port.getMessage() == "port sim://debuglog replaces bus.port sim://default"
    assert config.funcName == port.funcName == "resolve_config"  # the caller, not DebugLog


def collector_at_exit(*args: str) -> tuple[bool, int, int]:
    """(collector on, objects frozen, collections made) when a ``gimbalctl ARGS`` run,
    as the program, exits."""
    code = ("import atexit, gc, sys\n"
            "def made(): return sum(s['collections'] for s in gc.get_stats())\n"
            "atexit.register(lambda: sys.stderr.write("
            "f'\\nGC {gc.isenabled()} {gc.get_freeze_count()} {made() - before}'))\n"
            "from gimbalctl.cli import main\n"
            "before = made()\n"
            "main()")
    on, frozen, collections = stderr_of(code, *args).rsplit("\nGC ", 1)[1].split()
    return on == "True", int(frozen), int(collections)


@pytest.mark.parametrize("args", [("status", "--help"), ("--port", "sim://startup-gc?state=none",
                                                          "status")])
def test_start_up_runs_without_the_garbage_collector_and_freezes_what_it_made(
        args: tuple[str, ...]) -> None:
    on, frozen, collections = collector_at_exit(*args)
    assert on  # back on for whatever follows start-up
    assert frozen > 10_000  # the modules, classes and config start-up made
    assert collections <= 5  # not the dozens start-up would cost with it on


def test_a_program_calling_main_keeps_its_collector_as_it_is(
        capsys: pytest.CaptureFixture[str]) -> None:
    import gc

    from gimbalctl.cli import main

    frozen = gc.get_freeze_count()
    gc.disable()
    try:
        main(["--port", "sim://startup-own?state=none", "status"])
        assert not gc.isenabled()
    finally:
        gc.enable()
    main(["--help"])
    assert gc.isenabled() and gc.get_freeze_count() == frozen
    shown = capsys.readouterr().out
    assert "gimbal lock" in shown and "Commands:" in shown  # both did run


if __name__ == "__main__":
    Path(help_text.__file__).write_text(help_text_source(), encoding="utf-8")
    Path(builtin_data.__file__).write_text(builtin_data_source(), encoding="utf-8")
