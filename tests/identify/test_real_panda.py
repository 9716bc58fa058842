"""The real Panda log of Gaz et al. (2019, RA-L 4(4)): fitted on the first 60 % by time, checked on
the last 40 % against the published model's and a plain least-squares fit's residuals (the figures of
the data's README). Skips without the data (``<repo>/../shared/data`` or ``PIDROBUST_DATA``)."""

import os
from pathlib import Path

import numpy as np
import pytest

import pidrobust
from pidrobust.identify.preprocess import split_by_time
from pidrobust.identify.solve import pseudo_inertia
from pidrobust.io.logs import read_log

DATA = Path(os.environ.get("PIDROBUST_DATA", Path(__file__).resolve().parents[2].parent / "shared" / "data"))
LOG = DATA / "panda-gaz-2019" / "exciting_traj_1.npz"
#: The data README's per-joint RMS residuals [N m] on the last 40 %.
PUBLISHED = np.array([0.386, 0.701, 0.344, 0.480, 0.177, 0.156, 0.073])
PLAIN_LS = np.array([0.325, 0.400, 0.283, 0.409, 0.110, 0.134, 0.057])

pytestmark = pytest.mark.skipif(not LOG.is_file(), reason=f"the real Panda log is not at {LOG}")


@pytest.fixture(scope="module")
def panda_fit():
    robot = pidrobust.load_robot("panda", lock_fingers=True)
    fit_log, check_log = split_by_time(read_log(LOG, robot=robot), 0.6)
    return pidrobust.identify(fit_log, robot, validate=check_log, armature=True)


def test_beats_the_published_model_and_stays_near_plain_least_squares(panda_fit):
    """Held-out RMS per joint <= the published model's on every joint and <= 1.1x plain least squares."""
    rms = panda_fit.residuals["validation"]["rms"]
    assert np.all(rms <= PUBLISHED), rms
    assert np.all(rms <= 1.1 * PLAIN_LS), rms


def test_real_fit_is_physically_consistent(panda_fit):
    """Every body's pseudo-inertia is positive definite; friction levels and armature are >= 0."""
    f = panda_fit.fitted
    assert all(np.linalg.eigvalsh(pseudo_inertia(b))[0] > 0 for b in f.inertias)
    assert np.all(f.friction >= 0) and np.all(f.armature >= 0)
    assert f.settings.constrained
