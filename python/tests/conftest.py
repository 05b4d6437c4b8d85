"""The tests import the cdacn package the build made (build/python, or CDACN_BUILD_DIR/python)
and run the cdacn binary next to it for the CLI comparisons."""
import os
import pathlib
import sys

sys.dont_write_bytecode = True  # nothing written into the source tree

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
