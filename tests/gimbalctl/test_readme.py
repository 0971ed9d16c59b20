"""Every command and Python example in README.md runs, as written, on the simulator."""

from __future__ import annotations

import os
import re
import shlex
import signal
import subprocess
import sys
from pathlib import Path

import pytest

from .cli_runner import command

ROOT = Path(__file__).resolve().parents[2]
README = (ROOT / "README.md").read_text(encoding="utf-8")
BLOCKS = re.findall(r"```(sh|python)\n(.*?)```", README, flags=re.DOTALL)
SERVERS = ("--pty", "--listen", "serve")


SHELL_BLOCKS = [body for kind, body in BLOCKS if kind == "sh"]


def commands(block: str) -> list[str]:
    """The shell commands of one README block, in order, one per `&&`-joined step."""
    found = []
    for line in block.strip().splitlines():
        for step in line.split("&&"):
            step = step.strip()
            if step.startswith(("python3 -m venv", ".venv/bin/pip")):
                continue  # installing: what CI and this test run in already
            found.append(step.removeprefix(".venv/bin/"))
    return found


def run(step: str, cwd: Path) -> None:
    words = shlex.split(step)
    if words[0] == "gimbalctl":
        argv = command(*words[1:])
    elif words[:3] == ["python", "-m", "pytest"]:
        return  # the test suite itself: this is it
    elif words[:2] == ["python", "-m"]:
        argv = [sys.executable, *words[1:]]
    else:
        pytest.fail(f"README command not understood by this test: {step}")
    if any(flag in words for flag in SERVERS):
        serve(argv, cwd)
        return
    done = subprocess.run(argv, cwd=cwd, capture_output=True, text=True, timeout=120,
                          check=False)
    assert done.returncode == 0, f"{step}\n{done.stdout}\n{done.stderr}"


def serve(argv: list[str], cwd: Path) -> None:
    """A server command: it prints its port first and ends cleanly on Ctrl-C."""
    proc = subprocess.Popen(argv, cwd=cwd, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True)
    try:
        assert proc.stdout is not None
        first = proc.stdout.readline().strip()
        assert first.startswith(("/dev/", "socket://", "serving ")), first
        proc.send_signal(signal.SIGINT)
        assert proc.wait(timeout=20) == (130 if "serve" in argv else 0)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
        for stream in (proc.stdout, proc.stderr):
            if stream is not None:
                stream.close()


def test_the_readme_has_the_two_setup_commands_first() -> None:
    first, second = (body.strip() for _, body in BLOCKS[:2])
    assert "pip install" in first and "gimbalctl" in first
    assert "pip install" in second and "pytest" in second


def test_the_readme_teaches_by_commands() -> None:
    assert sum(len(commands(block)) for block in SHELL_BLOCKS) > 20


@pytest.mark.parametrize("block", SHELL_BLOCKS,
                         ids=[f"{n}:{block.split()[0]}" for n, block in enumerate(SHELL_BLOCKS)])
def test_every_readme_command_runs(block: str, tmp_path: Path) -> None:
    """Each block of commands in order, from a fresh simulator (as a reader may start at
    any section)."""
    os.symlink(ROOT / "configs", tmp_path / "configs")
    for step in commands(block):
        run(step, tmp_path)


@pytest.mark.parametrize("code", [body for kind, body in BLOCKS if kind == "python"])
def test_every_readme_python_example_runs(code: str, tmp_path: Path) -> None:
    done = subprocess.run([sys.executable, "-c", code], cwd=tmp_path, capture_output=True,
                          text=True, timeout=120, check=False)
    assert done.returncode == 0, done.stderr
