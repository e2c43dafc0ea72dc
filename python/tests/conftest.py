"""Shared helpers of the Python tests: the repository's paths and the `shac` command line."""

import os
import pathlib
import shutil
import subprocess

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[2]
MODELS = ROOT / "models"


def shac_cli() -> str:
    """The `shac` binary: $SHAC_BIN, else the newest of target/{release,debug}/shac, else
    `shac` on PATH; the tests that need it are skipped without one, unless $CI is set."""
    explicit = os.environ.get("SHAC_BIN")
    if explicit:
        return explicit
    built = [p for p in (ROOT / "target" / "release" / "shac", ROOT / "target" / "debug" / "shac") if p.is_file()]
    if built:
        return str(max(built, key=lambda p: p.stat().st_mtime))
    found = shutil.which("shac")
    if found:
        return found
    if os.environ.get("CI"):
        pytest.fail("no `shac` binary: build it with `cargo build --bin shac` or set SHAC_BIN")
    pytest.skip("no `shac` binary (cargo build --bin shac, or set SHAC_BIN)")


@pytest.fixture
def cli():
    return shac_cli()


def run_cli(cli: str, *args: str, stdin: str = "", cwd=None) -> subprocess.CompletedProcess:
    return subprocess.run([cli, *args], input=stdin, capture_output=True, text=True, cwd=cwd, timeout=600)
