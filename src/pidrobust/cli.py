"""Command line: ``pidrobust <command> ...``.

Each command is a function ``cmd_<name>(args) -> int`` registered with its argument parser in
:func:`build_parser`. Bad arguments exit with status 2 and a one-line reason.
"""

from __future__ import annotations

import argparse
import sys

import numpy as np

from .exceptions import PidRobustError


class _Parser(argparse.ArgumentParser):
    def error(self, message: str):  # one line, status 2, no usage dump
        self.exit(2, f"{self.prog}: error: {message}\n")


def cmd_check(args) -> int:
    """Cross-check the paper URDF's Pinocchio dynamics against the paper's closed forms."""
    from . import paper
    from .robot import load_robot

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
    return 0 if worst < 1e-9 else 1


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="pidrobust", description="Robust PID tracking control of robot arms on Pinocchio.")
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)
    p = sub.add_parser("check", help="cross-check the paper arm's URDF dynamics against the paper")
    p.add_argument("--samples", type=int, default=1000)
    p.add_argument("--seed", type=int, default=0)
    p.set_defaults(func=cmd_check)
    # Each feature module adds its own commands: register(sub) -> None.
    for module in _COMMAND_MODULES:
        import importlib

        importlib.import_module(module, __package__).register(sub)
    return parser


# Modules that define register(subparsers); one line each.
_COMMAND_MODULES: list[str] = [
    ".viz.meshcat_cli",
]


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return int(args.func(args) or 0)
    except PidRobustError as exc:
        print(f"pidrobust {args.command}: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"pidrobust {args.command}: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
