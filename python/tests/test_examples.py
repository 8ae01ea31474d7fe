"""The examples and the benchmark compile (CI installs neither PyTorch nor Ray, so they are
run by hand: docs/python.md has their figures)."""

import pathlib
import py_compile

import pytest

HERE = pathlib.Path(__file__).resolve().parents[1]


@pytest.mark.parametrize("path", ["examples/sb3_dqn.py", "examples/rllib.py", "bench.py"])
def test_it_compiles(path, tmp_path):
    py_compile.compile(str(HERE / path), cfile=str(tmp_path / "out.pyc"), doraise=True)


def test_the_benchmark_runs():
    import subprocess
    import sys

    out = subprocess.run(
        [sys.executable, str(HERE / "bench.py"), "--seconds", "0.05", "--envs", "2"],
        check=True, capture_output=True, text=True,
    ).stdout
    assert "VectorEnv(2), camera, total" in out
