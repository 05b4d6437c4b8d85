"""The tests import the cdacn package the build made (build/python, or CDACN_BUILD_DIR/python)
and run the cdacn binary next to it for the CLI comparisons."""
import os
import pathlib
import sys

sys.dont_write_bytecode = True  # nothing written into the source tree

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[2]
BUILD = pathlib.Path(os.environ.get("CDACN_BUILD_DIR", ROOT / "build"))
sys.path.insert(0, str(BUILD / "python"))


@pytest.fixture(scope="session")
def cdacn_binary() -> pathlib.Path:
    path = BUILD / "cdacn"
    if not path.is_file():
        pytest.fail(f"no cdacn binary at {path}: build first (scripts/setup.sh)")
    return path
