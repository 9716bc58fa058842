"""Importing pidrobust sets OpenMP defaults only where they can act and the user did not opt out."""

import os
import subprocess
import sys

import pytest

PROBE = "import os{pre}; import pidrobust; print(os.environ.get('OMP_WAIT_POLICY'), os.environ.get('GOMP_SPINCOUNT'))"


def _env_after_import(pre: str = "", **env) -> str:
    clean = {k: v for k, v in os.environ.items() if k not in ("OMP_WAIT_POLICY", "GOMP_SPINCOUNT")}
    out = subprocess.run(
        [sys.executable, "-c", PROBE.format(pre=pre)], env={**clean, **env}, capture_output=True, text=True, check=True
    )
    return out.stdout.strip()


@pytest.mark.parametrize(
    ("pre", "env", "expected"),
    [
        ("", {}, "PASSIVE 100000"),
        ("", {"OMP_WAIT_POLICY": "ACTIVE"}, "ACTIVE 100000"),
        ("", {"PIDROBUST_OPENMP_DEFAULTS": "0"}, "None None"),
        ("; import pinocchio", {}, "None None"),
    ],
    ids=["defaults", "user value kept", "opted out", "pinocchio already loaded"],
)
def test_openmp_defaults_at_import(pre, env, expected):
    """Defaults fill only unset variables, before Pinocchio loads; an opt-out or an already loaded Pinocchio leaves the environment alone."""
    assert _env_after_import(pre, **env) == expected
