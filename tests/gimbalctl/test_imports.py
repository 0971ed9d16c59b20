"""The core stays light: importing gimbalctl pulls in no numerical or SDK packages."""

from __future__ import annotations

import json
import subprocess
import sys

from .cli_runner import spawn


def test_import_gimbalctl_loads_no_heavy_modules() -> None:
    code = ("import sys, json, gimbalctl; "
            "print(json.dumps(sorted(m.split('.')[0] for m in sys.modules)))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True).stdout
    loaded = set(json.loads(out))
    assert "gimbalctl" in loaded
    assert not loaded & {"numpy", "scipy", "dynamixel_sdk", "scservo_sdk", "serial",
                         "firmware_sim", "click"}



def test_the_version_is_the_installed_packages_and_read_only_when_asked() -> None:
    code = ("import sys, json, gimbalctl, gimbalctl.cli.app, gimbalctl.config.rig; "
            "gimbalctl.config.rig.default_config(); before = 'importlib.metadata' in sys.modules; "
            "from importlib.metadata import version; "
            "print(json.dumps([before, gimbalctl.__version__, version('gimbalctl')]))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True).stdout
    before, ours, installed = json.loads(out)
    assert before is False  # start-up does not pay for importlib.metadata
    assert ours == installed
    shown = spawn("--version", check=True).stdout
    assert shown.strip() == f"gimbalctl, version {installed}"
