"""The tests import the cdacn package the build made (build/python, or CDACN_BUILD_DIR/python)
and run the cdacn binary next to it for the CLI comparisons."""
import os
import pathlib
import sys

sys.dont_write_bytecode = True  # nothing written into the source tree


def _cpu_flags():
    try:
        with open("/proc/cpuinfo") as f:
            return next((set(line.split(":", 1)[1].split()) for line in f
                         if line.startswith("flags")), set())
    except OSError:
        return set()


# Gymnasium's reference physics calls numpy's float64 sin and cos. On a CPU with AVX-512 numpy
# (1.22 on) takes them from its AVX512_SKX loops (SVML's, within 4 ulp; on this project's
# AVX-512 machine 63% of values differ from libm's), so there Gymnasium's own trajectories
# differ in their last bits from the same Gymnasium on other CPUs. cdacn's envs use libm's, as
# numpy does everywhere else; the tests compare against numpy's libm path on every machine
# (docs/env/pendulum.md). Read when numpy is first imported, so set here, before any test
# module imports it; test_gymnasium.py checks that it took.
if "numpy" not in sys.modules and {"avx512f", "avx512cd", "avx512bw", "avx512dq",
                                   "avx512vl"} <= _cpu_flags():
    os.environ.setdefault("NPY_DISABLE_CPU_FEATURES", "AVX512_SKX")

import pytest

# CDACN_HIDE_GYMNASIUM=1: gymnasium cannot be imported, as on a machine without it (Debian 12
# does not package it), so that cdacn's own fallback classes are what the tests see.
# test_gymnasium.py runs the portable tests again that way, in a subprocess.
if os.environ.get("CDACN_HIDE_GYMNASIUM"):
    class _HideGymnasium:
        def find_spec(self, name, path=None, target=None):
            if name == "gymnasium" or name.startswith("gymnasium."):
                raise ImportError(f"{name} is hidden (CDACN_HIDE_GYMNASIUM)")
            return None

    sys.meta_path.insert(0, _HideGymnasium())
    for _name in [n for n in sys.modules if n == "gymnasium" or n.startswith("gymnasium.")]:
        del sys.modules[_name]

ROOT = pathlib.Path(__file__).resolve().parents[2]
BUILD = pathlib.Path(os.environ.get("CDACN_BUILD_DIR", ROOT / "build"))
sys.path.insert(0, str(BUILD / "python"))


@pytest.fixture(scope="session")
def cdacn_binary() -> pathlib.Path:
    path = BUILD / "cdacn"
    if not path.is_file():
        pytest.fail(f"no cdacn binary at {path}: build first (scripts/setup.sh)")
    return path
