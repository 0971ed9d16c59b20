"""Which config and port a command line chooses: flag > environment > the user's file >
the built-in simulated rig.

Only os (and the error classes): the lean ``status`` through a serve (``cli.lean``) needs
the choice without the config's classes, and ``resolve_config`` makes the same choice
before it loads.
"""

from __future__ import annotations

import os
from collections.abc import Mapping

from gimbalctl.errors import ConfigError

ENV_CONFIG = "GIMBALCTL_CONFIG"
ENV_PORT = "GIMBALCTL_PORT"
MAX_FILE_BYTES = 1 << 20
"""A config or keyframe file is text a person wrote: refuse anything bigger than 1 MB."""


def builtin_text() -> str:
    """The built-in config's TOML text, read beside this module.

    gimbalctl is installed as files, so the path is enough: importlib.resources would
    import tempfile, shutil and zipfile on every start for the same bytes.
    """
    with open(os.path.join(os.path.dirname(__file__), "builtin.toml"), encoding="utf-8") as f:
        return f.read()


def user_config_path(environ: Mapping[str, str] | None = None) -> str:
    """``$XDG_CONFIG_HOME/gimbalctl/config.toml`` (``~/.config`` when XDG_CONFIG_HOME is unset)."""
    env = os.environ if environ is None else environ
    home = env.get("XDG_CONFIG_HOME") or os.path.join(os.path.expanduser("~"), ".config")
    return os.path.join(home, "gimbalctl", "config.toml")


def chosen_config_file(path: str | None, environ: Mapping[str, str]) -> str | None:
    """The config file to load: ``path`` (--config), else $GIMBALCTL_CONFIG, else the
    user's file when there is one; None for the built-in config."""
    if chosen := path or environ.get(ENV_CONFIG):
        return chosen
    user_path = user_config_path(environ)
    return user_path if os.path.exists(user_path) else None


def chosen_port(port: str | None, environ: Mapping[str, str]) -> str | None:
    """The port that replaces the config's bus.port: ``port`` (--port), else
    $GIMBALCTL_PORT; None keeps the config's."""
    return port or environ.get(ENV_PORT) or None


def read_text(path: str | os.PathLike[str], what: str = "config") -> str:
    """The text of the file at ``path``, read at most MAX_FILE_BYTES (so /dev/zero cannot
    hang us); ConfigError naming the file if it cannot be read or is too big."""
    source = os.fspath(path)
    try:
        with open(source, "rb") as file:
            raw = file.read(MAX_FILE_BYTES + 1)
    except OSError as exc:
        raise ConfigError(f"{source}: cannot read {what}: {exc.strerror or exc}") from None
    if len(raw) > MAX_FILE_BYTES:
        raise ConfigError(f"{source}: larger than {MAX_FILE_BYTES // (1 << 20)} MB: too big "
                          f"for a {what}")
    try:
        return raw.decode("utf-8")
    except UnicodeDecodeError:
        raise ConfigError(f"{source}: not UTF-8 text") from None
