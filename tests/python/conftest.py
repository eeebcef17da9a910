# Shared fixtures of the Python module's tests: where the CLI, the source and build trees are, and
# a helper that runs the CLI (ctest passes the paths in the environment: tests/python/CMakeLists.txt).
import os
import pathlib
import subprocess

import pytest

SOURCE_DIR = pathlib.Path(os.environ.get("GONIO_SOURCE_DIR", pathlib.Path(__file__).parents[2]))
BUILD_DIR = pathlib.Path(os.environ.get("GONIO_BUILD_DIR", SOURCE_DIR / "build" / "release"))
CLI = os.environ.get("GONIO_CLI", str(BUILD_DIR / "src" / "cli" / "gonio"))
PYTHON = os.environ.get("GONIO_PYTHON", "/usr/bin/python3")
DATA = SOURCE_DIR / "data_synthetic"


def run_cli(*args, check=True, cwd=None):
    """Runs the gonio CLI and returns the CompletedProcess (text output)."""
    result = subprocess.run([CLI, *map(str, args)], capture_output=True, text=True, cwd=cwd)
    if check and result.returncode != 0:
        raise AssertionError(f"gonio {' '.join(map(str, args))} exited {result.returncode}: {result.stderr}")
    return result


@pytest.fixture
def cli():
    return run_cli


@pytest.fixture(scope="session")
def plastic_csv():
    return DATA / "plastic.csv"


@pytest.fixture(scope="session")
def merl_file(tmp_path_factory):
    """A whole MERL table (90 x 90 x 180 cells, 35 MB) of the plastic material, made by the CLI."""
    path = tmp_path_factory.mktemp("merl") / "plastic.binary"
    run_cli("export", DATA / "plastic.json", "--to", "merl", "-o", path)
    return path
