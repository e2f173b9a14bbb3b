"""Fixtures shared by the Python tests."""
import os
import subprocess
import sys

import pytest

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))


@pytest.fixture(scope="module")
def small_weights(tmp_path_factory):
    """export.py's untrained stride_small network (seed 3), written once per test module."""
    out = tmp_path_factory.mktemp("w") / "small.safetensors"
    subprocess.run([sys.executable, os.path.join(ROOT, "weights", "export.py"), "--arch", "stride_small", "--random",
                    "--seed", "3", "--out", str(out)], check=True, capture_output=True)
    return out
