"""Fixtures of the module's tests: the repository, the CLI binary the module is compared with,
and small configs that train in a second or two."""

import os
import subprocess
from pathlib import Path

import pytest

import cumulearn

REPO = Path(__file__).resolve().parents[2]

#: Two test blocks of 500 trials on 2 seeds of each of the paper's 3 conditions (6 worlds),
#: as tests/suite/cli.rs makes its short runs.
SHORT = ["--trials", "1000", "--seeds", "2", "--set", "run.test_every=500", "--set", "run.test_trials=5"]


def short_config() -> cumulearn.Config:
    """The config that `SHORT` makes on the command line."""
    config = cumulearn.Config.paper()
    config.set("run.trials", 1000)
    config.set("run.seeds", 2)
    config.set("run.test_every", 500)
    config.set("run.test_trials", 5)
    return config


@pytest.fixture(scope="session")
def cli():
    """Runs the `cumulearn` binary of this checkout (CUMULEARN_BIN, else target/release/):
    returns the completed process."""
    binary = Path(os.environ.get("CUMULEARN_BIN", REPO / "target" / "release" / "cumulearn"))
    if not binary.exists():
        pytest.fail(f"no cumulearn binary at {binary}: run `cargo build --release` first, or set CUMULEARN_BIN")

    def run(*args, check=True):
        done = subprocess.run([str(binary), *map(str, args)], capture_output=True, text=True)
        if check and done.returncode != 0:
            pytest.fail(f"cumulearn {' '.join(map(str, args))} exited {done.returncode}: {done.stderr}")
        return done

    return run


def summary_sans_wall(path: Path) -> str:
    """summary.json without its wall time, the one line two runs of a config may differ in
    (as tests/suite/shards.rs compares them)."""
    lines = (path / "summary.json").read_text().splitlines()
    kept = [l for l in lines if not l.strip().startswith('"wall_seconds"')]
    assert len(kept) + 1 == len(lines), "one wall_seconds line"
    return "\n".join(kept)
