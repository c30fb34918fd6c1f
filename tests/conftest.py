import zlib

import numpy as np
import pytest

from accuracy.io import demo_pair
from golden import preset
from golden.frame import matcher_lines


@pytest.fixture(scope="session")
def demo():
    """(left, right, truth) of the motorcycle pair at 640x480."""
    left, right, truth, _ = demo_pair(preset("paper"))
    return left, right, truth


@pytest.fixture(scope="session")
def demo_lines(demo):
    """(I_l, I_r) of every line of the motorcycle pair, as the matcher sees them."""
    left, right, _ = demo
    return matcher_lines(left, right, preset("paper"))


@pytest.fixture
def rng(request):
    # crc32, not hash(): Python salts str hashes per process, which made every run draw other data
    seed = zlib.crc32(request.node.name.encode())
    print(f"seed {seed}")
    return np.random.default_rng(seed)
