"""Files are read for what they hold now: a URDF edited, truncated or deleted between two builds
is seen by the second build on every path that takes a robot source (load_robot, build_scenario,
Tuner, sweep, the analyses), never answered from a cache keyed by its name."""

from __future__ import annotations

import os

import numpy as np
import pytest

from pidrobust import load_robot
from pidrobust._files import content_key
from pidrobust.exceptions import RobotLoadError
from tests.urdf_text import Link, chain_urdf, limit_tag

#: Two links, l1's mass a placeholder (`write`).
ARM = chain_urdf(
    "fresh_arm",
    [
        Link("0 0 1", limit_tag(-3, 3, 50), "MASS1", "0.2 0 0", (0.01, 0.01, 0.01)),
        Link("0 0 1", limit_tag(-3, 3, 20), "1.0", "0.2 0 0", (0.01, 0.01, 0.01), origin="0.4 0 0"),
    ],
)

#: Gains that need no design: the builds stay fast, and the plant is what changes.
SPEC = {"controller": "robust-pid", "gamma": 0.5, "m_hat": 1.0, "duration": 0.05, "dt": 1e-3}


def write(path, mass: str) -> None:
    """The arm with link l1's mass (same length for 2.0 and 3.0: size alone cannot tell)."""
    path.write_text(ARM.replace("MASS1", mass))


def truncate(path) -> None:
    path.write_text(path.read_text()[: len(ARM) // 2])


def link_mass(robot) -> float:
    """The mass [kg] of link l1 in a Robot."""
    return float(robot.model.inertias[robot.model.getJointId("j1")].mass)


@pytest.fixture
def arm(tmp_path, monkeypatch):
    """A URDF file ``arm.urdf`` in a fresh working folder, named relatively as a user would."""
    monkeypatch.chdir(tmp_path)
    write(tmp_path / "arm.urdf", "2.0")
    return tmp_path / "arm.urdf"


def _build_scenario(source):
    from pidrobust.io.scenario_spec import build_scenario

    return build_scenario({"robot": source, **SPEC}).plant


def _spec_robot(source):
    from pidrobust.io.scenario_spec import spec_robot

    return spec_robot(source)


def _tuner(source):
    from pidrobust.viz.tuner import Tuner

    tuner = Tuner(source, view=False, **{k: SPEC[k] for k in ("gamma", "m_hat", "duration", "dt")})
    return tuner.robot


def _resolve_robot(source):
    from pidrobust.studies.analysis._common import resolve_robot

    return resolve_robot(source)


BUILDERS = {
    "load_robot": load_robot,
    "build_scenario": _build_scenario,
    "spec_robot": _spec_robot,
    "Tuner": _tuner,
    "analysis resolve_robot": _resolve_robot,
}


@pytest.mark.parametrize("name", list(BUILDERS))
def test_second_build_sees_the_new_mass(arm, name):
    """Each path that takes a URDF path sees a link mass edited in place between two builds."""
    build = BUILDERS[name]
    assert link_mass(build("arm.urdf")) == pytest.approx(2.0)
    write(arm, "3.0")
    assert link_mass(build("arm.urdf")) == pytest.approx(3.0)


@pytest.mark.parametrize("name", list(BUILDERS))
def test_truncated_file_is_an_error_on_the_second_build(arm, name):
    """A file truncated after a first build is reported on the second, not answered from a cache."""
    build = BUILDERS[name]
    build("arm.urdf")
    truncate(arm)
    with pytest.raises(RobotLoadError, match="arm.urdf"):
        build("arm.urdf")


@pytest.mark.parametrize("name", list(BUILDERS))
def test_deleted_file_is_an_error_on_the_second_build(arm, name):
    """A file deleted after a first build is reported (it does not exist), not answered from a cache."""
    build = BUILDERS[name]
    build("arm.urdf")
    arm.unlink()
    with pytest.raises(RobotLoadError, match="does not exist"):
        build("arm.urdf")


def test_same_name_in_another_folder_is_another_file(tmp_path, monkeypatch):
    """The same relative name in another working folder is another file: its own mass."""
    for folder, mass in (("a", "2.0"), ("b", "3.0")):
        (tmp_path / folder).mkdir()
        write(tmp_path / folder / "arm.urdf", mass)
    for folder, mass in (("a", 2.0), ("b", 3.0)):
        monkeypatch.chdir(tmp_path / folder)
        assert link_mass(_build_scenario("arm.urdf")) == pytest.approx(mass)


def test_sweep_sees_the_file_as_it_is_now(arm):
    """sweep(): a second sweep over the same URDF path runs the edited arm (another result), and
    refuses a truncated or deleted file before running."""
    from pidrobust.batch.sweep import sweep

    base = {"robot": "arm.urdf", **SPEC}
    first = sweep(base, {"seed": [0]}).rows[0]["metrics"]["max_abs_error"]
    write(arm, "3.0")
    second = sweep(base, {"seed": [0]}).rows[0]["metrics"]["max_abs_error"]
    assert not np.allclose(first, second)
    truncate(arm)
    with pytest.raises(RobotLoadError, match="arm.urdf"):
        sweep(base, {"seed": [0]})
    arm.unlink()
    with pytest.raises(RobotLoadError, match="does not exist"):
        sweep(base, {"seed": [0]})


def _analyses():
    from pidrobust.studies import analysis

    return {
        "gamma_sweep": lambda s: analysis.gamma_sweep(s, [0.5], m_hat=1.0, duration=0.05, dt=1e-3),
        "sampling_limit": lambda s: analysis.sampling_limit(s, gamma=0.5, m_hat=1.0),
        "attenuation_study": lambda s: analysis.attenuation_study(s, signals=1, duration=0.05),
        "monte_carlo": lambda s: analysis.monte_carlo(s, samples=1, controllers=("robust-pid",), duration=0.05),
    }


@pytest.mark.parametrize("name", ["gamma_sweep", "sampling_limit", "attenuation_study", "monte_carlo"])
def test_analyses_refuse_a_file_truncated_or_deleted_since_a_first_load(arm, name):
    """Every analysis taking a robot source loads the file as it is now: after a first load of
    the arm (which fills the caches), a truncated and then a deleted file is an error naming it."""
    run = _analyses()[name]
    _resolve_robot("arm.urdf"), _spec_robot("arm.urdf")  # the caches the analyses use, filled
    truncate(arm)
    with pytest.raises(RobotLoadError, match="arm.urdf"):
        run("arm.urdf")
    arm.unlink()
    with pytest.raises(RobotLoadError, match="does not exist"):
        run("arm.urdf")


def test_content_key_follows_the_bytes(tmp_path):
    """content_key: the same bytes give the same key, an edit of equal size a new one, a deleted
    file, URDF text and a name the bare source; a folder is not hashed."""
    path = tmp_path / "a.urdf"
    write(path, "2.0")
    key = content_key(str(path))
    assert key == content_key(str(path)) and key[1] == os.path.abspath(path)
    write(path, "3.0")
    assert content_key(str(path)) != key
    path.unlink()
    assert content_key(str(path)) == (str(path),)
    assert content_key("<robot/>") == ("<robot/>",) and content_key("ur5") == ("ur5",)
    assert content_key(str(tmp_path)) == (str(tmp_path),)
