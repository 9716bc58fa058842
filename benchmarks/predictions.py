"""The design's predicted worst error against the simulated run (issue 22's acceptance table).

For each arm and setting (designed robust PID, default reference, 3 s): actual max|e|, the design's
predicted error, their ratio, the dominant term, and whether the ratio (within [1/3, 1.5] where
the error is above 1e-5 rad) and the tolerance flag (where the error is not within 30 % of the
tolerance) hold. SO-100 with typical friction runs at dt = 2.5e-5 s: at the default 1e-4 s its
friction damping is refused before the run (an explicit step cannot hold it).

    python benchmarks/predictions.py [--arms ur5,panda] [--json]
"""

from __future__ import annotations

import argparse
import json

import numpy as np

from pidrobust.io.scenario_spec import build_scenario
from pidrobust.sim.simulate import simulate

ARMS = ("ur5", "panda", "kinova", "xarm7", "z1", "so100")
SETTINGS = {
    "default": {},
    "typical": {"friction": "typical"},
    "bumpless-typical": {"friction": "typical", "bumpless": True},
}


def rows(arms=ARMS):
    """One dict per arm, setting and joint."""
    for arm in arms:
        for name, extra in SETTINGS.items():
            spec = {"robot": arm, "duration": 3.0, "lock_fingers": arm == "panda", **extra}
            if arm == "so100" and "friction" in extra:
                spec["dt"] = 2.5e-5
            scenario, design = build_scenario(spec, with_design=True)
            actual = simulate(scenario).metrics().max_abs_error
            for j, joint in enumerate(design.joint_names):
                a, p, tol = float(actual[j]), float(design.predicted_error[j]), design.tolerance
                yield {
                    "arm": arm,
                    "setting": name,
                    "joint": joint,
                    "actual": a,
                    "predicted": p,
                    "ratio": p / a if a > 0 else float("inf"),
                    "dominant": design.dominant[j],
                    "ratio_ok": a <= 1e-5 or 1 / 3 <= p / a <= 1.5,
                    "flag_ok": abs(a - tol) <= 0.3 * tol or bool(design.flagged[j]) == (a > tol),
                }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--arms", default=",".join(ARMS))
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args()
    table = list(rows(args.arms.split(",")))
    if args.json:
        print(json.dumps(table))
        return
    print("| arm | setting | joint | actual [rad] | predicted [rad] | pred/actual | mostly from | holds |")
    print("|---|---|---|---|---|---|---|---|")
    for r in table:
        holds = (
            "yes"
            if r["ratio_ok"] and r["flag_ok"]
            else ("ratio" if not r["ratio_ok"] else "") + (" flag" if not r["flag_ok"] else "")
        )
        print(
            f"| {r['arm']} | {r['setting']} | {r['joint']} | {r['actual']:.3g} | {r['predicted']:.3g} | "
            f"{r['ratio']:.2f} | {r['dominant']} | {holds} |"
        )
    bad = sum(not (r["ratio_ok"] and r["flag_ok"]) for r in table)
    print(
        f"\n{len(table) - bad} of {len(table)} joints hold; ratios {np.min([r['ratio'] for r in table if r['actual'] > 1e-5]):.2f}"
        f"-{np.max([r['ratio'] for r in table if r['actual'] > 1e-5]):.2f} where actual > 1e-5 rad"
    )


if __name__ == "__main__":
    main()
