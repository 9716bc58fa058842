"""The numbers a refactor must not move: digests of 18 runs, compared bit for bit.

Every friction kind (none, viscous + Coulomb with and without smoothing, Stribeck, Dahl, LuGre, a
Python friction model), every law (robust PID, PID, PD + gravity, computed torque, Eq. 5, Eq. 5 +
7, ros2-pid, a Python law), a measurement (noise and quantization), the delay, a torque limit,
``log_every``, a 7-joint arm, and the paper's batch and single runs: each run's logged arrays
(t, q, v, tau, tau_friction, tau_disturbance) hashed with SHA-256 of their bytes.

    python benchmarks/fingerprint.py --write benchmarks/fingerprint.json   # on the reference commit
    python benchmarks/fingerprint.py --check benchmarks/fingerprint.json   # after a change: exit 1 on any difference

The batch runs are also compared with the same scenarios run alone (batch == single bit for bit).
``--tables`` adds the paper's full study (every case and law, 20 s): its table metrics (max |e|,
2-norm, L2, peak torque per joint), compared to 1e-12 relative.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import sys
from dataclasses import replace

import numpy as np

import pidrobust
from pidrobust.control.laws import make_controller
from pidrobust.plant.disturbance import ConstantDisturbance
from pidrobust.plant.friction import Dahl, LuGre, Stribeck, ViscousCoulomb
from pidrobust.plant.measurement import Measurement
from pidrobust.studies.paper import cases

ARRAYS = ("t", "q", "v", "tau", "tau_friction", "tau_disturbance")


class _HalfViscous(ViscousCoulomb):
    """A user's friction subclass: the generic (Python) friction path."""


class _PythonPD(pidrobust.Controller):
    """A user's law: the generic (Python) law path."""

    name = "python-pd"
    uses_integral = False

    def torque(self, q, v, e, de, integral, q_ref, v_ref, a_ref):
        return 400.0 * e + 40.0 * de

    def linear_feedback(self, q):
        nv = q.shape[-1]
        return 400.0 * np.eye(nv), np.zeros((nv, nv)), 40.0 * np.eye(nv)


def digest(result) -> str:
    h = hashlib.sha256()
    for name in ARRAYS:
        h.update(np.ascontiguousarray(getattr(result, name), dtype=float).tobytes())
    return h.hexdigest()


def scenarios() -> dict:
    """Name -> Scenario, the 16 single runs (the paper batch adds two names)."""
    paper = pidrobust.load_robot("paper")
    panda = pidrobust.load_robot("panda")
    ref = cases.trajectory()
    base = dict(duration=0.4, dt=1e-4, disturbance=ConstantDisturbance([1.0, 0.5]))

    def law(name, **gains):
        return make_controller(name, nominal=paper.copy(), **gains)

    def run(controller, **options):
        return pidrobust.Scenario(paper, controller, ref, **{**base, **options})

    out = {
        "robust-pid/none": run(law("robust-pid")),
        "robust-pid/static": run(law("robust-pid"), friction=ViscousCoulomb(viscous=[0.2, 0.1], coulomb=[1.0, 0.5])),
        "robust-pid/static-smooth": run(
            law("robust-pid"), friction=ViscousCoulomb(viscous=[0.2, 0.1], coulomb=[1.0, 0.5], smoothing=0.01)
        ),
        "robust-pid/stribeck": run(
            law("robust-pid"),
            friction=Stribeck(coulomb=[1.0, 0.5], breakaway=[1.5, 0.8], stribeck_velocity=0.05, viscous=0.1),
        ),
        "robust-pid/dahl": run(law("robust-pid"), friction=Dahl(sigma0=[50.0, 40.0], sigma1=0.1, coulomb=[1.0, 0.5])),
        "robust-pid/lugre": run(
            law("robust-pid"),
            friction=LuGre(
                sigma0=[100.0, 80.0],
                sigma1=1.0,
                sigma2=0.1,
                coulomb=[1.0, 0.5],
                breakaway=[1.5, 0.8],
                stribeck_velocity=0.05,
            ),
        ),
        "robust-pid/python-friction": run(law("robust-pid"), friction=_HalfViscous(viscous=[0.2, 0.1], coulomb=0.3)),
        "pid/measurement": run(
            law("pid", Kp=2000.0, Ki=1000.0, Kd=150.0),
            measurement=Measurement(q_noise=1e-4, v_noise=1e-3, q_resolution=1e-4, v_resolution=1e-3, seed=3),
        ),
        "pd-gravity/delay": run(law("pd-gravity", Kp=2000.0, Kd=150.0), delay=True, control_period=5e-4),
        "computed-torque/limit": run(law("computed-torque"), torque_limit=[40.0, 15.0]),
        "paper-eq5/log_every": run(law("paper-eq5"), log_every=7, friction=Dahl(sigma0=50.0, coulomb=0.5)),
        "nonlinear-hinf/static": run(law("nonlinear-hinf"), friction=ViscousCoulomb(viscous=0.1, coulomb=0.4)),
        "ros2-pid/limit": run(make_controller("ros2-pid", Kp=2000.0, Ki=1000.0, Kd=150.0), torque_limit=[40.0, 15.0]),
        "python-law/none": run(_PythonPD()),
        "robust-pid/panda": pidrobust.Scenario(
            panda,
            make_controller("robust-pid", gamma=0.3, kp=25.0, kv=10.0),
            _panda_reference(panda),
            duration=0.2,
            dt=2e-4,
            friction=ViscousCoulomb(viscous=0.1, coulomb=0.5),
        ),
        "computed-torque/panda": pidrobust.Scenario(
            panda,
            make_controller("computed-torque", nominal=panda.copy()),
            _panda_reference(panda),
            duration=0.2,
            dt=2e-4,
        ),
    }
    return out


def _panda_reference(panda):
    from pidrobust.model.trajectory import SumOfSines

    q0 = np.asarray(panda.q_home, dtype=float)
    return SumOfSines(
        offset=q0, amplitude=0.1 * np.ones((1, panda.nq)), omega=np.ones((1, panda.nq)), phase=np.zeros((1, panda.nq))
    )


def paper_batch() -> list:
    """Two of the paper's cases (static friction; with the random torque too), robust PID, 1 s each."""
    return [
        cases.scenario("case2-static", "robust-pid", duration=1.0),
        cases.scenario("case3-static", "robust-pid", duration=1.0),
    ]


def fingerprint() -> dict:
    out = {name: digest(pidrobust.simulate(s)) for name, s in scenarios().items()}
    batch = paper_batch()
    results = pidrobust.simulate_batch(batch)
    for s, r in zip(batch, results, strict=True):
        out[f"paper-batch/{s.label}"] = digest(r)
        single = digest(pidrobust.simulate(replace(s)))
        if single != out[f"paper-batch/{s.label}"]:
            out[f"paper-batch/{s.label}"] += " != single " + single
    return out


TABLE_KEYS = ("max_abs_error", "norm2", "l2", "peak_torque")


def tables() -> dict:
    """``table/<case>/<law>/<metric>`` -> per-joint values of the paper's study (`run_study`)."""
    from pidrobust.studies.paper.reproduce import run_study, table_rows

    rows = table_rows(run_study(jobs=1))
    return {f"table/{r['case']}/{r['controller']}/{k}": r[k] for r in rows for k in TABLE_KEYS}


def _same(want, got) -> bool:
    if isinstance(want, list) and isinstance(got, list):
        return len(want) == len(got) and all(
            abs(a - b) <= 1e-12 * max(abs(a), abs(b), 1e-300) for a, b in zip(want, got, strict=True)
        )
    return want == got


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    group = parser.add_mutually_exclusive_group()
    group.add_argument("--write", help="write the digests to this JSON file")
    group.add_argument("--check", help="compare with the digests of this JSON file")
    parser.add_argument("--tables", action="store_true", help="add the paper study's tables (about 10 s more)")
    args = parser.parse_args(argv)
    got = fingerprint()
    if args.tables:
        got.update(tables())
    if args.write:
        with open(args.write, "w") as f:
            json.dump(got, f, indent=1, sort_keys=True)
            f.write("\n")
    if args.check:
        with open(args.check) as f:
            want = json.load(f)
        if not args.tables:
            want = {k: v for k, v in want.items() if not k.startswith("table/")}
        bad = [name for name in sorted(set(want) | set(got)) if not _same(want.get(name), got.get(name))]
        for name in bad:
            print(f"DIFFERS {name}: {want.get(name)} -> {got.get(name)}")
        print(f"{len(got)} runs, {len(bad)} differ")
        return 1 if bad else 0
    print(json.dumps(got, indent=1, sort_keys=True))
    return 0


if __name__ == "__main__":
    sys.exit(main())
