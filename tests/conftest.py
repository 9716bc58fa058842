import os

import numpy as np
import pytest
from hypothesis import HealthCheck, settings

import pidrobust
import pidrobust.studies.paper.cases

#: The property-based tests' profile: reproducible (derandomized: the same examples on every run,
#: no example database), small enough that the whole hypothesis suite runs in CI well under two
#: minutes, no per-example deadline (a shared CI machine is noisy). HYPOTHESIS_PROFILE=thorough
#: draws more examples for a local hunt.
settings.register_profile(
    "ci",
    max_examples=25,
    deadline=None,
    derandomize=True,
    database=None,
    print_blob=True,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much],
)
settings.register_profile("thorough", parent=settings.get_profile("ci"), max_examples=500, derandomize=False)
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "ci"))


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


# ---------------------------------------------------------------- simulation-core fixtures
#: A two-axis Cartesian (x-y prismatic) table: constant M = diag(m_x + m_y, m_y), C = 0 and, with
#: gravity along -z, G = 0. The model on which Eq. 5 + Eq. 7 reduces to the robust PID of Eq. 8.
CARTESIAN_URDF = """<?xml version="1.0"?>
<robot name="cartesian_xy">
  <link name="base"/>
  <joint name="x" type="prismatic">
    <parent link="base"/><child link="carriage"/>
    <axis xyz="1 0 0"/><limit lower="-10" upper="10" effort="100" velocity="10"/>
  </joint>
  <link name="carriage">
    <inertial><mass value="2.0"/><inertia ixx="0.1" ixy="0" ixz="0" iyy="0.1" iyz="0" izz="0.1"/></inertial>
  </link>
  <joint name="y" type="prismatic">
    <parent link="carriage"/><child link="slider"/>
    <axis xyz="0 1 0"/><limit lower="-10" upper="10" effort="100" velocity="10"/>
  </joint>
  <link name="slider">
    <inertial><mass value="0.5"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial>
  </link>
</robot>
"""


@pytest.fixture(scope="session")
def cartesian_robot():
    return pidrobust.load_robot(CARTESIAN_URDF)


@pytest.fixture(scope="session")
def paper_reference():
    return pidrobust.studies.paper.cases.trajectory()
