"""The core stays light: importing gimbalctl pulls in no numerical or SDK packages."""

from __future__ import annotations

import json
import subprocess
import sys


def test_import_gimbalctl_loads_no_heavy_modules() -> None:
    code = ("import sys, json, gimbalctl; "
            "print(json.dumps(sorted(m.split('.')[0] for m in sys.modules)))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True).stdout
    loaded = set(json.loads(out))
    assert "gimbalctl" in loaded
    assert not loaded & {"numpy", "scipy", "dynamixel_sdk", "scservo_sdk", "serial",
                         "firmware_sim", "click"}

