"""``pidrobust view``: a robot or a result in Meshcat, served on 127.0.0.1 or exported as HTML.

    pidrobust view --robot ur5                          # the robot at its home configuration
    pidrobust view --robot paper --q 0.5 1.0            # ... at a configuration [rad]
    pidrobust view --result run.npz [--speed 0.5]       # animate a saved Result
    pidrobust view --case 1 --html case1.html           # a paper case, exported (no server)

Without ``--html`` it prints the URL and serves until interrupted (Ctrl-C or SIGTERM).
Heavy imports (meshcat, Pinocchio's visualizer) happen only when the command runs.
"""

from __future__ import annotations

import argparse
import signal
import sys
import time

from pidrobust.cli.common import add_output, count, finite_float, positive_float

__all__ = ["DEFAULT_CASE_DURATION", "register", "run_paper_case"]

#: Simulated time of ``--case`` runs unless ``--duration`` says otherwise [s].
DEFAULT_CASE_DURATION = 10.0


def register(subparsers) -> None:
    """Add the ``view`` command to ``pidrobust``'s sub-command parsers."""
    p = subparsers.add_parser(
        "view",
        help="show a robot or animate a result in Meshcat (browser, 127.0.0.1 only) or export HTML",
        description="Show a robot (at --q or its home configuration) or animate a result in Meshcat. "
        "Prints the URL and serves on 127.0.0.1 until interrupted, or with --html writes a "
        "self-contained HTML file and exits.",
    )
    p.add_argument(
        "--robot",
        metavar="SOURCE",
        help="'paper', an example-robot-data name or a URDF path (default: the result's plant, or 'paper' for --case)",
    )
    what = p.add_mutually_exclusive_group()
    what.add_argument("--result", metavar="FILE.npz", help="a result saved with Result.save to animate")
    what.add_argument(
        "--case", metavar="NAME", help="run one of the paper's cases (e.g. case1, case2-dahl) and animate it"
    )
    what.add_argument(
        "--q", type=finite_float, nargs="+", metavar="Q", help="configuration to show [rad or m], nq values"
    )
    add_output(
        p,
        "--html",
        example="view.html",
        metavar="FILE",
        help="write a self-contained HTML file (plays offline) and exit",
    )
    p.add_argument(
        "--port", type=count(65535, 0), default=None, help="first port to try (default 7000; the next ones while taken)"
    )
    p.add_argument("--speed", type=positive_float, default=1.0, help="playback speed, 1 = real time (default 1)")
    p.add_argument(
        "--duration",
        type=positive_float,
        default=None,
        help=f"simulated time of --case [s] (default {DEFAULT_CASE_DURATION:g})",
    )
    p.add_argument("--controller", default=None, help="controller of --case (default robust-pid)")
    p.add_argument("--no-ghost", action="store_true", help="do not draw the reference as a translucent arm")
    p.add_argument("--no-paths", action="store_true", help="do not draw the end-effector paths")
    p.add_argument("--open", action="store_true", help="also open the page in the default web browser")
    p.set_defaults(func=cmd_view)


def cmd_view(args: argparse.Namespace) -> int:
    """Run ``pidrobust view``; returns the exit status."""
    from pidrobust.exceptions import ParameterError
    from pidrobust.model.loader import load_robot
    from pidrobust.viz import meshcat as mv

    for option in ("duration", "controller"):
        if getattr(args, option) is not None and args.case is None:
            raise ParameterError(f"--{option} applies to --case only")
    result, robot_source = _result_and_robot(args)
    if result is not None and args.robot is None:
        # rebuild the simulated arm as it was: same source, same locked joints
        robot = load_robot(robot_source, lock=dict(result.settings.get("locked_joints") or []))
    else:
        robot = load_robot(robot_source)
    if result is not None and list(robot.joint_names) != list(result.joint_names):
        raise ParameterError(
            f"{args.result!r} was simulated on joints {list(result.joint_names)}, --robot {robot_source!r} has "
            f"{list(robot.joint_names)}; give the robot it was simulated on (or drop --robot)"
        )
    animation = {"speed": args.speed, "ghost": not args.no_ghost, "paths": not args.no_paths}

    if args.html:
        view = mv.MeshcatView(robot)
        _fill(view, robot, result, args.q, animation)
        path = view.save_html(args.html)
        print(f"wrote {path} ({path.stat().st_size / 1e6:.1f} MB): open it in a browser, no server needed")
        return 0

    port = mv.DEFAULT_PORT if args.port is None else args.port
    with mv.MeshcatView(robot, live=True, port=port) as view:
        _fill(view, robot, result, args.q, animation)
        if args.port is not None and args.port not in (0, view.server.port):
            print(f"port {args.port} is taken; using {view.server.port}")

        def announce() -> None:
            print(f"Meshcat view of {robot.name!r}: {view.url}")
            if result is not None:
                print(
                    f"animation: {view.duration:.3g} s at speed {args.speed:g} (Animations panel: play / pause / scrub)"
                )
            print("serving on 127.0.0.1 only; press Ctrl-C to stop", flush=True)
            if args.open:
                view.open()

        return _serve(view, announce)


def _fill(view, robot, result, q, animation: dict) -> None:
    if result is None:
        view.show(q)
    else:
        view.animate(result, **animation)


def _serve(view, announce=None) -> int:
    """Call ``announce()`` (print the URL), then wait until interrupted (Ctrl-C, SIGTERM) or until the
    server dies. The signal handlers are in place before the URL is printed, so a Ctrl-C sent as soon
    as the URL appears stops the command cleanly."""
    from pidrobust.exceptions import ViewerError

    def stop(signum, frame):
        raise KeyboardInterrupt

    # SIGINT too: a shell starts background jobs with SIGINT ignored, and this command is meant to stop on it.
    previous = {sig: signal.signal(sig, stop) for sig in (signal.SIGINT, signal.SIGTERM)}
    try:
        if announce is not None:
            announce()
        while view.server.alive:
            time.sleep(0.2)
    except KeyboardInterrupt:
        print("stopped", flush=True)
        return 0
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)
    raise ViewerError(f"the Meshcat server exited unexpectedly; its log: {view.server.log!r}")


def _result_and_robot(args):
    """The result to animate (or None) and the robot source to load."""
    from pidrobust.exceptions import ParameterError
    from pidrobust.sim.result import Result

    if args.result:
        result = Result.load(args.result)
        if result.diverged is not None:
            from pidrobust.sim.result import divergence_note

            print(f"pidrobust view: warning: {args.result}: {divergence_note(result.diverged)}", file=sys.stderr)
        source = args.robot or result.settings.get("plant_source") or result.settings.get("plant")
        if source == "URDF text":
            raise ParameterError(f"{args.result!r} was simulated from URDF text; pass --robot FILE.urdf")
        if not source:
            raise ParameterError(f"{args.result!r} does not name its robot; pass --robot SOURCE")
        return result, source
    if args.case:
        if args.robot not in (None, "paper"):
            raise ParameterError(f"--case runs the paper arm; drop --robot {args.robot!r}")
        duration = DEFAULT_CASE_DURATION if args.duration is None else args.duration
        return run_paper_case(args.case, duration, args.controller or "robust-pid"), "paper"
    if args.robot is None:
        raise ParameterError("give --robot SOURCE, --result FILE.npz or --case NAME")
    return None, args.robot


def run_paper_case(name: str, duration: float, controller: str = "robust-pid"):
    """The `Result` of the paper's case ``name`` over ``duration`` [s]."""
    from pidrobust.studies import paper

    return paper.run_case(name, controller, duration=duration)
