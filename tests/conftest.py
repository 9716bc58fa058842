import numpy as np
import pytest

import pidrobust


@pytest.fixture(scope="session")
def paper_robot():
    return pidrobust.load_robot("paper")


@pytest.fixture(scope="session")
def ur5():
    return pidrobust.load_robot("ur5")


@pytest.fixture(scope="session")
def panda():
    return pidrobust.load_robot("panda")


@pytest.fixture
def rng():
    return np.random.default_rng(12345)
