"""``pidrobust check``: the paper URDF's Pinocchio dynamics against the paper's closed forms.

Exits 0 when M(q), C(q, v) and G(q) agree to 1e-9 over ``--samples`` random states, else 1.
"""

from __future__ import annotations

import argparse

import numpy as np

from pidrobust.cli.common import count, seed

__all__ = ["register"]

#: Largest allowed |Pinocchio - closed form| over all entries of M [kg m^2], C [kg m^2/s], G [N m].
TOLERANCE = 1e-9
#: Most random states one check compares (about 30 us each: a few minutes).
MAX_SAMPLES = 10**7


def cmd_check(args: argparse.Namespace) -> int:
    """Cross-check the paper URDF's Pinocchio dynamics against the paper's closed forms."""
    from pidrobust.model.loader import load_robot
    from pidrobust.studies import paper

    robot = load_robot("paper")
    rng = np.random.default_rng(args.seed)
    worst = 0.0
    for _ in range(args.samples):
        q, v = rng.uniform(-np.pi, np.pi, 2), rng.uniform(-3, 3, 2)
        worst = max(
            worst,
            np.abs(robot.mass_matrix(q) - paper.mass_matrix(q)).max(),
            np.abs(robot.coriolis_matrix(q, v) - paper.coriolis_matrix(q, v)).max(),
            np.abs(robot.gravity(q) - paper.gravity(q)).max(),
        )
    print(f"{robot}: max |Pinocchio - paper closed form| over {args.samples} states = {worst:.3e}")
    return 0 if worst < TOLERANCE else 1


def register(sub) -> None:
    """Add ``pidrobust check`` to the sub-command parsers ``sub``."""
    p = sub.add_parser("check", help="cross-check the paper arm's URDF dynamics against the paper")
    p.add_argument("--samples", type=count(MAX_SAMPLES), default=1000, help="random states to compare")
    p.add_argument("--seed", type=seed, default=0, help="seed of the random states, in [0, 2**64)")
    p.set_defaults(func=cmd_check)
