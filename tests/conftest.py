import os
import sys

import pytest

sys.path.insert(0, os.path.dirname(__file__))


@pytest.fixture(scope="session")
def gear():
    from mlg_pin import Gear
    return Gear.load()
