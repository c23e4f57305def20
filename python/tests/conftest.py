"""Shared paths and the `uio-fdi` command for the tests."""

import os
import pathlib
import shutil
import subprocess

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[2]
DESIGNS = ROOT / "designs"


def cli_command():
    """The `uio-fdi` command: $UIO_FDI_CLI, else `cargo run --release`."""
    exe = os.environ.get("UIO_FDI_CLI")
    if exe:
        return [exe]
    cargo = shutil.which("cargo")
    if cargo is None:
        pytest.fail("set UIO_FDI_CLI to the uio-fdi binary, or put cargo on PATH")
    return [cargo, "run", "--release", "--quiet", "--manifest-path", str(ROOT / "Cargo.toml"), "--"]


@pytest.fixture(scope="session")
def cli():
    """Run `uio-fdi ARGS...`; fail the test with its stderr if it fails."""
    base = cli_command()

    def run(*args):
        out = subprocess.run(base + [str(a) for a in args], capture_output=True, text=True)
        assert out.returncode == 0, f"uio-fdi {' '.join(map(str, args))}: {out.stderr}"
        return out.stdout

    return run
