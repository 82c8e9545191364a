"""Shared fixtures: the repository root and the `horde` CLI built by
`cargo test --release --workspace` (or `cargo build --release`), which the
tests compare the package with. `HORDE_BIN` overrides its path."""

import json
import os
import pathlib
import subprocess

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[2]


@pytest.fixture(scope="session")
def root():
    return ROOT


@pytest.fixture(scope="session")
def horde_cli():
    exe = pathlib.Path(os.environ.get("HORDE_BIN", ROOT / "target" / "release" / "horde"))
    if not exe.is_file():
        pytest.fail(f"the horde CLI is not built at {exe} (cargo build --release, or set HORDE_BIN)")

    def run(*args, json_out=True):
        out = subprocess.run(
            [str(exe), *map(str, args)], check=True, capture_output=True, text=True
        )
        return json.loads(out.stdout) if json_out else out.stdout

    return run
