"""Without the mujoco package, ``--plant mujoco`` is one line, before any kernel is tried."""

from __future__ import annotations

import subprocess
import sys

import pytest

pytestmark = pytest.mark.hostile_cli

#: A process without mujoco (its import raises) and without a cached MuJoCo kernel, as on a fresh install.
PROGRAM = """
import sys
sys.modules["mujoco"] = None
sys.modules["mujoco.rollout"] = None
from cyclic_arm.errors import NativeBuildError
from cyclic_arm.native import mujoco_kernel

def no_kernel():
    raise NativeBuildError("the MuJoCo kernel needs mujoco: pip install 'cyclic_arm[mujoco]'")

mujoco_kernel.mujoco_kernel = no_kernel
from cyclic_arm.cli import main
sys.exit(main(["run", "two_link_paper", "--plant", "mujoco", "--cycles", "1"]))
"""


def test_mujoco_missing_is_one_line():
    done = subprocess.run([sys.executable, "-c", PROGRAM], capture_output=True, text=True, timeout=300, check=False)
    err = [line for line in done.stderr.splitlines() if line.strip()]
    assert done.returncode == 2, done.stderr
    assert err == ["error: plant.engine: the MuJoCo plant needs mujoco: pip install 'cyclic_arm[mujoco]'"], err
