"""Tune a controller by hand: sliders, and the run redrawn at each move (Jupyter, ipywidgets).

``Tuner(robot, controller="robust-pid", **scenario options)`` holds a scenario of the spec
grammar (`pidrobust.io.scenario_spec.build_scenario`: the keys of the CLI and of sweep
files) and re-runs it whenever a slider moves: the law's gains, the control period, the
friction model and its level, a payload at the flange and a constant disturbance torque, for
all joints together or one joint at a time. Each run redraws the tracking error and the torque
per joint, the metrics table with the design's predicted worst error beside the simulated one
(`pidrobust.control.design.design_robust_pid`, robust PID only), the stability check
(the largest stable control period against the chosen one) and a Meshcat view of the run.
`Tuner.save_spec` writes the setting as a spec file (TOML: ``pidrobust simulate --spec FILE``,
a sweep's ``[base]``) and `Tuner.export` the gains as ``pidrobust export`` writes them (the
ros2_control file, with the errors as exported and with the full law); the widget has a button for
each. ``pidrobust tune`` serves the widget alone as a page (Voilà).

```python
from pidrobust.viz.tuner import Tuner

tuner = Tuner("paper")            # the paper's case 1 over 10 s; a notebook shows it as a widget
result = tuner.set(gamma=0.02)    # what the sliders do, from code: returns the new Result
tuner.result.metrics().max_abs_error, tuner.scenario.controller.gamma
```

What the tuner sets (``.set(**values)``, the sliders): the law's gains of
`pidrobust.control.gains.GAINS` (a number: every joint; a list: one per joint),
``control_period`` [s] (a multiple of ``dt``), ``friction`` (``"none"``, ``"static"`` or a model the
arm's registry entry parameterizes, e.g. ``"dahl"`` on the paper arm), ``friction_level``
(its Coulomb level per joint [N m]), ``payload_kg`` (a point mass at the flange [kg], plant
only) and ``disturbance`` (a constant torque per joint [N m]). Any other spec key (``duration``,
``dt``, ``noise``, ``torque_limit``, ...) is passed on as it is.

CHOICES:
- the figure is a matplotlib Agg figure drawn to PNG into an ``ipywidgets.Image``, not an
  ipympl canvas: it shows in every frontend (JupyterLab, Notebook, Voila, VS Code) without a
  front-end extension, the same bytes land in a saved notebook and on the documentation site,
  and one PNG of a reused figure costs a fraction of a run;
- the Meshcat view is live (`MeshcatView` on a loopback-only server of this process): the
  viewer page opens once per tuner, geometry included, and each run sends it only the new
  animation (`MeshcatView.animate` with ``keep_camera``), so the camera stays where the user turned
  it. The browser must reach the kernel's 127.0.0.1 (a local Jupyter or ``pidrobust tune``);
  ``view="recorded"`` sends the whole self-contained page at each run instead (a remote kernel);
- slider moves are queued to one worker thread, which takes all the moves made while it ran
  and runs the latest values once (coalescing); ``.set`` runs in the caller's thread;
- an unstable setting (the control period at or above the stable one) and a diverged run are
  shown with their reason while the last good run stays on screen and in `Tuner.result`;
- the default horizon is 10 s (the spec grammar's is 20 s); the default disturbance is the
  arm's registry entry's when it is a constant torque (the paper arm: Td = (-10, 20) N m, the
  paper's case 1), else none.
"""

from __future__ import annotations

import base64
import html
import io
import math
import threading
import time
import warnings
from pathlib import Path

import numpy as np

from pidrobust.exceptions import (
    DimensionError,
    ParameterError,
    PidRobustError,
    SimulationDiverged,
    UnstableSettingsError,
    ViewerError,
)

__all__ = ["Tuner"]

#: The tuner's own settings (beyond the law's gains), in slider order.
SETTINGS = ("control_period", "friction", "friction_level", "payload_kg", "disturbance")
#: Multiples of dt the control-period slider offers (roughly log-spaced).
PERIOD_MULTIPLES = (1, 2, 3, 4, 5, 6, 8, 10, 12, 15, 20, 25, 30, 40, 50, 60, 80, 100)
#: Decades each side of a gain's starting value its log slider spans.
GAIN_DECADES = 2.0
#: Default horizon [s].
DEFAULT_DURATION = 10.0
ALL = "all joints"
#: The live view: keyframes per second of the run, at most this many keyframes, points per path line
#: (what one update sends: about 39 kB of animation for UR5 over 10 s), height [px].
VIEW_FPS = 10.0
VIEW_FRAMES = 40
VIEW_PATH_POINTS = 300
VIEW_HEIGHT = 360
#: What ``view=`` takes: True (live), "recorded" or False.
VIEW_MODES = (True, False, "live", "recorded")


def _widgets():
    try:
        import ipywidgets
    except ImportError:
        raise ImportError(
            "the tuner needs ipywidgets: pip install ipywidgets (or pip install 'pidrobust[notebooks]')"
        ) from None
    return ipywidgets


def _text_numbers(values) -> str:
    """Numbers as spec text that reads back exactly (repr of each float)."""
    return ",".join(repr(float(x)) for x in np.atleast_1d(values))


class Tuner:
    """An interactive tuner of one scenario (see the module notes).

    Args:
        robot: an arm `pidrobust.load_robot` takes (``"paper"``, ``"ur5"``, a URDF path) or
            a `Robot`.
        controller: a name of `pidrobust.control.laws.CONTROLLERS`.
        view: draw a Meshcat view of each run: True (or "live", a loopback-only server; each run
            sends the new animation only), "recorded" (the whole static page at each run) or False.
        dpi: resolution of the figure [dots per inch].
        options: scenario spec keys (`pidrobust.io.scenario_spec`) and the tuner's settings
            (``control_period``, ``friction``, ``friction_level``, ``payload_kg``, ``disturbance``) and
            gains as starting values. Gains not given are the arm's published ones (the paper
            arm) or designed for the control period (`pidrobust.control.design.design_robust_pid`).

    Attributes:
        result: the last good `Result`; scenario: its Scenario.
        design: the `RobustPIDDesign` of the last good run's gains
            (None for other laws).
        stable_period: the largest stable control period [s] of the current setting.
        error: why the last setting did not give a run (an exception), or None.
        runs: how many runs the tuner has made.
        widget: the ipywidgets object to display (a Tuner that is a cell's value shows it).

    Raises:
        ParameterError: an invalid option (the message names it), or a starting setting that does
            not run (unstable or diverged: nothing good to show).
    """

    def __init__(
        self, robot="paper", controller: str = "robust-pid", *, view: bool | str = True, dpi: int = 72, **options
    ):
        from pidrobust.control.gains import GAINS
        from pidrobust.io.scenario_spec import build_scenario, check_spec, renamed_keys, spec_robot

        if not any(view is mode or (isinstance(view, str) and view == mode) for mode in VIEW_MODES):
            raise ParameterError(f"view must be True, False, 'live' or 'recorded', got {view!r}")
        options = renamed_keys(options, what="Tuner setting")
        if controller not in GAINS:
            raise ParameterError(f"unknown controller {controller!r}; valid names: {', '.join(GAINS)}")
        self.controller_name = controller
        self.gain_names: tuple[str, ...] = GAINS[controller]
        self._dpi = int(dpi)
        tuned = {k: options.pop(k) for k in SETTINGS if k in options}
        base = {"robot": robot, "controller": controller, "duration": DEFAULT_DURATION, **options}
        check_spec({k: v for k, v in base.items() if k not in SETTINGS})
        self._base = base
        loads = {key: base.get(key) for key in ("lock", "armature", "model")}
        self.robot = spec_robot(robot, base.get("lock_fingers", False), **loads)
        nv = self.robot.nv
        self.joint_names = tuple(self.robot.joint_names)
        # the starting gains: the spec's (given, the arm's published ones, or designed for the period)
        start = build_scenario({**base, "control_period": tuned.get("control_period")})
        self.dt = float(start.dt)
        self._values: dict = {}
        for name in self.gain_names:
            self._values[name] = np.broadcast_to(np.asarray(getattr(start.controller, name), dtype=float), (nv,)).copy()
        entry = self.robot.entry
        self.friction_models = ("none", "static", *sorted(set(entry.friction) - {"static"} if entry else ()))
        self._values["control_period"] = float(start.control_period or self.dt)
        self._values["friction"] = "none"
        self._values["friction_level"] = self._default_friction_level()
        self._values["payload_kg"] = 0.0
        self._values["disturbance"] = self._default_disturbance()
        self.result = None
        self.scenario = None
        self.design = None
        self.stable_period = math.nan
        self.error: Exception | None = None
        self.runs = 0
        self.status = ""
        self._run_lock = threading.RLock()
        self._pending: dict = {}
        self._pending_lock = threading.Lock()
        self._wake = threading.Event()
        self._idle = threading.Event()
        self._idle.set()
        self._worker: threading.Thread | None = None
        self._syncing = False
        self._figure = None
        self._view = None
        self._want_view = bool(view)
        self._view_runs = 0
        self._view_mode = "recorded" if view == "recorded" else "live"
        self._build_widget()
        values = dict(tuned)
        values.update({k: base.pop(k) for k in list(base) if k in self.gain_names})
        try:
            self.set(**values)
        except (UnstableSettingsError, SimulationDiverged) as exc:
            raise ParameterError(f"the starting setting does not run: {exc}") from None

    # ------------------------------------------------------------------ settings
    def _default_friction_level(self) -> np.ndarray:
        entry = self.robot.entry
        nv = self.robot.nv
        for params in entry.friction.values() if entry else ():
            if "coulomb" in params:
                return np.broadcast_to(np.asarray(params["coulomb"], dtype=float), (nv,)).copy()
        from pidrobust.io.spec_text import parse_friction
        from pidrobust.plant.friction import TYPICAL_COULOMB  # the typical level: a fraction of the effort limit

        level = np.broadcast_to(parse_friction("static", self.robot).level(), (nv,)).astype(float)
        if np.all(level > 0):
            return level.copy()
        effort = np.asarray(self.robot.effort_limit, dtype=float)
        return np.where(effort > 0, TYPICAL_COULOMB * effort, 1.0)

    def _default_disturbance(self) -> np.ndarray:
        from pidrobust.io.spec_text import parse_spec

        entry = self.robot.entry
        nv = self.robot.nv
        text = entry.disturbance if entry is not None else None
        if text:
            name, positional, keywords = parse_spec(text)
            if name == "constant" and not keywords and len(positional) in (1, nv):
                return np.broadcast_to(np.asarray(positional, dtype=float), (nv,)).copy()
        return np.zeros(nv)

    @property
    def values(self) -> dict:
        """The current settings: the gains and the tuner's settings (arrays of shape (nv,) per joint)."""
        return {k: (v.copy() if isinstance(v, np.ndarray) else v) for k, v in self._values.items()}

    def spec(self, values: dict | None = None) -> dict:
        """The scenario spec of ``values`` (default: the current settings), for
        `build_scenario`."""
        v = self._values if values is None else values
        spec = {k: x for k, x in self._base.items()}
        for name in self.gain_names:
            spec[name] = np.asarray(v[name], dtype=float).tolist()
        period = float(v["control_period"])
        spec["control_period"] = None if period == self.dt else period
        model = v["friction"]
        spec["friction"] = "none" if model == "none" else f"{model}:coulomb={_text_numbers(v['friction_level'])}"
        td = np.asarray(v["disturbance"], dtype=float)
        spec["disturbance"] = f"constant:{_text_numbers(td)}" if np.any(td != 0) else "none"
        spec["payload_kg"] = float(v["payload_kg"]) or None
        return spec

    @classmethod
    def from_spec(cls, spec: dict, **options) -> Tuner:
        """A tuner of a scenario spec (`build_scenario`'s keys: a file `save_spec` wrote, read with
        `pidrobust.io.spec_file.load_scenario_spec`, or ``pidrobust tune``'s options).

        The spec's friction model and its Coulomb level, constant disturbance, ``payload_kg``,
        control period and gains are the sliders' starting values; its other keys are the
        scenario's. Keys set to None take the tuner's defaults (a 10 s run, the arm's own
        disturbance). ``options`` go to `Tuner` (``view``, ``dpi``).

        Raises:
            ParameterError: what the sliders cannot hold: friction keys other than ``coulomb``, a
                disturbance other than one constant torque.
        """
        robot, controller, given = cls.spec_settings(spec)
        return cls(robot, controller, **options, **given)

    @staticmethod
    def spec_settings(spec: dict) -> tuple:
        """``(robot, controller, options)`` of `from_spec`: what `Tuner` is called with (checked
        here without loading the robot; raises as `from_spec`)."""
        from pidrobust.io.scenario_spec import renamed_keys
        from pidrobust.io.spec_text import parse_spec

        if not isinstance(spec, dict):
            raise ParameterError(f"a scenario spec must be a table of keys (a dict), got {spec!r}")
        given = {k: v for k, v in renamed_keys(dict(spec)).items() if v is not None}
        robot, controller = given.pop("robot", "paper"), given.pop("controller", "robust-pid")
        name, positional, keywords = parse_spec(str(given.pop("friction", "none")))
        if positional or set(keywords) - {"coulomb"}:
            raise ParameterError(
                f"the tuner sets a friction model and its Coulomb level (e.g. 'dahl:coulomb=4,0.5'); got "
                f"{spec['friction']!r}: drop its other keys (the model takes the arm's values)"
            )
        given["friction"] = name
        if "coulomb" in keywords:
            given["friction_level"] = keywords["coulomb"]
        if "disturbance" in given:
            texts = given.pop("disturbance")
            texts = [texts] if isinstance(texts, str) else list(texts)
            parsed = [parse_spec(str(text)) for text in texts]
            if len(parsed) != 1 or parsed[0][0] not in ("none", "constant") or parsed[0][2]:
                raise ParameterError(
                    f"the tuner sets one constant disturbance torque per joint (e.g. 'constant:-10,20'); got {texts!r}"
                )
            given["disturbance"] = parsed[0][1] if parsed[0][0] == "constant" else 0.0
        return robot, controller, given

    def save_spec(self, path) -> Path:
        """Write `spec` as a TOML spec file (``pidrobust simulate --spec FILE`` runs it; it is a
        sweep file of one point, its ``[base]``); atomic. Returns the path.

        Raises:
            ParameterError: a tuner of a Robot object (a file needs the robot's source).
        """
        from pidrobust.io.spec_file import save_scenario_spec

        return save_scenario_spec(self.spec(), path)

    def export(self, path, ros_distro: str = "jazzy", *, antiwindup_strategy: str | None = None, simulate=True):
        """Write the current gains as ``pidrobust export --format ros2-control`` writes them (a
        ros2_controllers ``pid_controller`` parameter file of ROS 2 ``ros_distro``, atomic) for the
        tuner's control period and torque limit, the tuner's joints included; returns the
        `GainExport`: its ``as_exported`` and ``full_law`` are the max |e| per joint [rad or m]
        of the tuner's scenario run with the exported controller and with the full law
        (``simulate=False``: not run).

        Raises:
            UnstableSettingsError: the gains are not stable at the control period.
            ParameterError: a law or release the export does not take.
        """
        from pidrobust.io.gain_files import export_from_spec, write_gains

        export = export_from_spec(
            self.spec(),
            distro=ros_distro,
            antiwindup_strategy=antiwindup_strategy,
            include_fingers=True,  # the tuner's joints: its spec locks what it locks
            simulate=simulate,
        )
        write_gains(export, path, "ros2-control")
        return export

    def _merged(self, values: dict) -> dict:
        """The current settings with ``values`` applied (checked; nothing is changed here)."""
        from pidrobust._checks import control_ratio, per_joint, scalar

        nv = self.robot.nv
        new = self.values
        for key, value in values.items():
            if key in self.gain_names or key in ("friction_level", "disturbance"):
                what = f"{key} [N m]" if key in ("friction_level", "disturbance") else key
                arr = per_joint(value, what, positive=key != "disturbance")
                if arr.shape not in ((), (1,), (nv,)):
                    raise DimensionError(f"{what} takes one value or one per joint ({nv}), got shape {arr.shape}")
                new[key] = np.broadcast_to(arr.reshape(-1) if arr.ndim else arr, (nv,)).astype(float).copy()
            elif key == "control_period":
                new[key] = control_ratio(scalar(value, "control_period [s]", positive=True), self.dt) * self.dt
            elif key == "friction":
                if value not in self.friction_models:
                    raise ParameterError(
                        f"unknown friction {value!r} for {self.robot.name!r}; valid names: {', '.join(self.friction_models)}"
                    )
                new[key] = value
            elif key == "payload_kg":
                new[key] = scalar(value, "payload_kg (a mass [kg])", nonnegative=True)
            else:
                raise ParameterError(
                    f"the tuner sets {', '.join((*self.gain_names, *SETTINGS))}; got {key!r} "
                    "(other scenario keys go to Tuner(...))"
                )
        return new

    # ------------------------------------------------------------------ running
    def set(self, **values):
        """Apply ``values`` (see the module notes), re-run, redraw; returns the new Result.

        A number sets every joint, a list one value per joint. Runs in the calling thread (slider
        moves waiting for the worker are applied first). ``control_dt`` is the deprecated spelling of
        ``control_period`` (accepted for this release with a DeprecationWarning).

        Raises:
            ParameterError: an invalid value (nothing is changed).
            UnstableSettingsError / SimulationDiverged: the setting is kept (the sliders show it)
                and its reason shown, while `result` stays the last good run.
        """
        from pidrobust.io.scenario_spec import renamed_keys

        values = renamed_keys(values, what="Tuner setting")
        with self._run_lock:
            with self._pending_lock:
                pending, self._pending = self._pending, {}
            merged = self._merged({**pending, **values})
            self._apply(merged)
            if self.error is not None:
                raise self.error
            return self.result

    def _apply(self, values: dict) -> None:
        """Build, check stability, run and redraw ``values`` (caller holds the run lock)."""
        from pidrobust.io.scenario_spec import build_scenario
        from pidrobust.sim.simulate import simulate, stability_limit

        start = time.perf_counter()
        self._values = values
        self._sync_sliders()
        try:
            scenario = build_scenario(self.spec(values))
        except PidRobustError as exc:
            self._fail(exc)
            return
        period = float(scenario.control_period or scenario.dt)
        try:
            self.stable_period = stability_limit(
                scenario.plant, scenario.controller, scenario.trajectory, scenario.duration, scenario.delay
            )
        except PidRobustError:  # no stability rule for this setting: the run says what it says
            self.stable_period = math.nan
        try:
            result = simulate(scenario)
        except (UnstableSettingsError, SimulationDiverged) as exc:
            self._fail(exc, period)
            return
        self.runs += 1
        self.error = None
        self.scenario, self.result = scenario, result
        self.design = self._design(scenario, values, period)
        self._seconds = time.perf_counter() - start
        self._redraw(period)

    def _design(self, scenario, values: dict, period: float):
        if self.controller_name != "robust-pid":
            return None
        from pidrobust.io.scenario_spec import design_for

        try:
            return design_for(
                self.robot,
                period,
                values,
                plant=scenario.plant,
                trajectory=scenario.trajectory,
                duration=scenario.duration,
                friction=scenario.friction,
                disturbance=scenario.disturbance,
                torque_limit=scenario.torque_limit,
                delay=scenario.delay,
                bumpless=bool(self._base.get("bumpless", False)),
            )
        except PidRobustError:
            return None

    def _fail(self, exc: Exception, period: float | None = None) -> None:
        self.error = exc
        kind = {UnstableSettingsError: "unstable", SimulationDiverged: "diverged"}.get(type(exc), "refused")
        kept = " The last good run stays on screen." if self.result is not None else ""
        self.status = f"{kind}: {exc}{kept}"
        if self._status is not None:
            self._status.value = (
                f'<div style="color: #b00020"><b>{html.escape(kind)}</b>: {html.escape(str(exc))}{kept}</div>'
                + self._stability_html(period)
            )

    # ------------------------------------------------------------------ drawing
    def _stability_html(self, period: float | None) -> str:
        if period is None or not math.isfinite(self.stable_period):
            return ""
        ok = period < self.stable_period
        verdict = "stable" if ok else "UNSTABLE"
        return (
            f"<div>stability: control period {period * 1e3:.4g} ms, largest stable period "
            f"{self.stable_period * 1e3:.4g} ms: <b>{verdict}</b> (x{self.stable_period / period:.3g})</div>"
        )

    def metrics_html(self) -> str:
        """The metrics table of the last good run, with the design's predicted worst error (HTML)."""
        if self.result is None:
            return ""
        m = self.result.metrics()
        predicted = None if self.design is None else self.design.predicted_error
        rows = []
        head = (
            "joint",
            "max |e| [rad]",
            "predicted max |e| [rad]",
            "rms e [rad]",
            "peak |tau| [N m]",
            "rms tau [N m]",
            "saturated",
        )
        for j, name in enumerate(self.result.joint_names):
            swatch = f'<span style="color: {self._colors[j]}">&#9632;</span>&nbsp;' if self._figure is not None else ""
            cells = (
                swatch + html.escape(name),
                f"{m.max_abs_error[j]:.3g}",
                "-" if predicted is None else f"{predicted[j]:.3g}",
                f"{m.rms_error[j]:.3g}",
                f"{m.peak_torque[j]:.4g}",
                f"{m.rms_torque[j]:.4g}",
                f"{m.saturated_fraction[j]:.1%}",
            )
            bold = ' style="font-weight: bold"' if self._joint() == j else ""
            rows.append(f"<tr{bold}>" + "".join(f"<td>{c}</td>" for c in cells) + "</tr>")
        th = "".join(
            f'<th style="white-space: nowrap; padding: 0 0.4em">{html.escape(_unbroken(h))}</th>' for h in head
        )
        return (
            '<div style="overflow-x: auto; max-width: 100%">'
            '<table class="pidrobust-metrics" style="border-collapse: collapse; font-size: small">'
            f"<thead><tr>{th}</tr></thead><tbody>{''.join(rows)}</tbody></table></div>"
        )

    def _status_html(self, period: float) -> str:
        v = self._values
        gains = ", ".join(f"{k} = {_short(v[k])}" for k in self.gain_names)
        return (
            f"<div><b>run {self.runs}</b> ({self._seconds:.2f} s): {html.escape(gains)}</div>"
            + self._stability_html(period)
        )

    @property
    def figure(self):
        """The matplotlib Figure of the last good run: tracking error and torque per joint."""
        if self._figure is None:
            from matplotlib.backends.backend_agg import FigureCanvasAgg
            from matplotlib.figure import Figure

            fig = Figure(figsize=(7.0, 4.6))
            FigureCanvasAgg(fig)
            axes = fig.subplots(2, 1, sharex=True)
            empty = np.zeros(0)
            self._lines = [[ax.plot(empty, empty, lw=1.2, label=n)[0] for n in self.joint_names] for ax in axes]
            axes[0].set_ylabel("e = q_ref - q [rad]")
            axes[1].set_ylabel("tau [N m]")
            axes[1].set_xlabel("t [s]")
            for ax in axes:
                ax.grid(True, alpha=0.3)
            # CHOICE: no legend and no title in the picture: the metrics table names each joint beside
            # its line's colour and gives max |e| (text is most of a redraw: both cost 0.3x the rest)
            from matplotlib.colors import to_hex

            self._colors = [to_hex(line.get_color()) for line in self._lines[0]]
            fig.subplots_adjust(left=0.12, right=0.98, top=0.97, bottom=0.1, hspace=0.12)
            self._axes = axes
            self._figure = fig
        return self._figure

    def _draw_figure(self) -> bytes:
        fig, r = self.figure, self.result
        selected = self._joint()
        for j in range(r.nv):
            width = 2.0 if selected == j else (1.2 if selected is None else 0.6)
            for lines, data in ((self._lines[0], r.error), (self._lines[1], r.tau)):
                lines[j].set_data(r.t, data[:, j])
                lines[j].set_linewidth(width)
        for ax in self._axes:
            ax.relim()
            ax.autoscale_view()
        buffer = io.BytesIO()
        fig.savefig(buffer, format="png", dpi=self._dpi)
        return buffer.getvalue()

    @property
    def view(self):
        """The `MeshcatView` of the runs (None without view): live, on a loopback-only server of its
        own, unless the tuner was made with ``view="recorded"``."""
        if self._view is None and self._want_view:
            from pidrobust.viz.meshcat import MeshcatView

            if self._view_mode == "live":
                try:
                    self._view = MeshcatView(self.robot, live=True, port=0, height=VIEW_HEIGHT)
                except ViewerError as exc:  # no server here (a sandbox): the whole page at each run
                    warnings.warn(
                        f"the live Meshcat view did not start ({exc}); the tuner sends the recorded page",
                        RuntimeWarning,
                        stacklevel=3,
                    )
                    self._view_mode = "recorded"
            if self._view is None:
                self._view = MeshcatView(self.robot, height=VIEW_HEIGHT)
        return self._view

    def _show_run(self) -> None:
        """Send the last good run to the view: the whole scene the first time, then its animation."""
        view = self.view
        if view is None or self.result is None:
            return
        first = self._view_runs == 0
        view.animate(
            self.result, fps=VIEW_FPS, max_frames=VIEW_FRAMES, path_points=VIEW_PATH_POINTS, keep_camera=not first
        )
        self._view_runs += 1
        if view.url is None:  # recorded: the whole page again
            self._meshcat.value = view.snapshot()._repr_html_()
        elif first:  # live: the page opens once; the server sends it each new animation
            self._meshcat.value = view.inline()._repr_html_()

    def _redraw(self, period: float) -> None:
        self.status = f"run {self.runs}: ok"
        self._png = self._draw_figure()
        self._image.value = self._png
        self._metrics.value = self.metrics_html()
        self._status.value = self._status_html(period)
        if self._want_view:
            self._show_run()

    def close(self) -> None:
        """Stop the live view's server (the widget stays, without its 3D view); safe to call twice."""
        if self._view is not None:
            self._view.close()

    # ------------------------------------------------------------------ widgets
    def _joint(self) -> int | None:
        choice = self._joint_choice.value if self._joint_choice is not None else ALL
        return None if choice == ALL else self.joint_names.index(choice)

    def _build_widget(self) -> None:
        w = _widgets()
        labels = {name: _LABELS.get(name, name) for name in (*self.gain_names, *SETTINGS)}
        # every label whole: the description column as wide as the longest label (CHOICE: 0.62 em a
        # character, the widest average of the sans-serif fonts JupyterLab and Voila use)
        width = 0.62 * max(len(x) for x in (*labels.values(), "joints")) + 0.8
        style = {"description_width": f"{width:.1f}em"}
        layout = w.Layout(width=f"{width + 20:.1f}em", max_width="100%")
        self._joint_choice = w.Dropdown(
            options=(ALL, *self.joint_names), value=ALL, description="joints", style=style, layout=layout
        )
        self._sliders: dict = {}
        for name in self.gain_names:
            value = float(self._values[name][0])
            center = math.log10(value)
            self._sliders[name] = w.FloatLogSlider(
                value=value,
                base=10,
                min=center - GAIN_DECADES,
                max=center + GAIN_DECADES,
                step=0.01,
                description=labels[name],
                readout_format=".4g",
                continuous_update=False,
                style=style,
                layout=layout,
            )
        self._add_setting_sliders(w, labels, style, layout)
        for name, slider in self._sliders.items():
            slider.observe(lambda change, name=name: self._moved(name, change["new"]), names="value")
        self._joint_choice.observe(lambda change: self._joint_changed(), names="value")
        self._status = w.HTML()
        self._metrics = w.HTML(layout=w.Layout(max_width="100%"))
        self._image = w.Image(format="png", layout=w.Layout(flex="1 1 480px", min_width="320px", max_width="640px"))
        self._meshcat = w.HTML(layout=w.Layout(flex="1 1 420px", min_width="320px"))
        controls = w.VBox([self._joint_choice, *self._sliders.values()], layout=w.Layout(flex="0 1 auto"))
        panel = w.VBox([self._status, self._metrics], layout=w.Layout(flex="1 1 420px", min_width="0"))
        wrap = {"display": "flex", "flex_flow": "row wrap", "align_items": "flex-start", "width": "100%"}
        self.widget = w.VBox(
            [
                w.HTML(f"<b>pidrobust tuner</b>: {html.escape(self.robot.name)}, {html.escape(self.controller_name)}"),
                w.Box([controls, panel], layout=w.Layout(**wrap, grid_gap="1em")),
                w.Box([self._image, self._meshcat], layout=w.Layout(**wrap)),
                self._save_row(w, style),
            ],
            layout=w.Layout(width="100%"),
        )
        self.widget.add_class("pidrobust-tuner")

    def _add_setting_sliders(self, w, labels: dict, style: dict, layout) -> None:
        """The sliders of the tuner's own settings: period, friction model and level, payload, Td."""
        periods = [(f"{k * self.dt * 1e3:g}\u00a0ms", k * self.dt) for k in PERIOD_MULTIPLES]
        if not any(abs(p - self._values["control_period"]) < 1e-15 for _, p in periods):
            periods = sorted(
                {*periods, (f"{self._values['control_period'] * 1e3:g}\u00a0ms", self._values["control_period"])},
                key=lambda x: x[1],
            )
        common = {"continuous_update": False, "style": style, "layout": layout}
        self._sliders["control_period"] = w.SelectionSlider(
            options=periods,
            value=min(periods, key=lambda x: abs(x[1] - self._values["control_period"]))[1],
            description=labels["control_period"],
            **common,
        )
        self._sliders["friction"] = w.Dropdown(
            options=self.friction_models, value="none", description=labels["friction"], style=style, layout=layout
        )
        level = float(self._values["friction_level"][0])
        self._sliders["friction_level"] = w.FloatLogSlider(
            value=level,
            base=10,
            min=math.log10(level) - 2,
            max=math.log10(level) + 1,
            step=0.01,
            description=labels["friction_level"],
            readout_format=".3g",
            **common,
        )
        mass = _total_mass(self.robot)
        self._sliders["payload_kg"] = w.FloatSlider(
            value=0.0,
            min=0.0,
            max=float(max(1.0, round(0.5 * mass, 1))),
            step=0.01,
            description=labels["payload_kg"],
            readout_format=".3g",
            **common,
        )
        td = self._values["disturbance"]
        effort = np.asarray(self.robot.effort_limit, dtype=float)
        reach = float(max(2 * np.abs(td).max(), 0.1 * (effort[effort > 0].max() if np.any(effort > 0) else 10.0), 1.0))
        self._sliders["disturbance"] = w.FloatSlider(
            value=float(td[0]),
            min=-reach,
            max=reach,
            step=reach / 200,
            description=labels["disturbance"],
            readout_format=".3g",
            **common,
        )

    def _save_row(self, w, style: dict):
        """The Save buttons: the spec as TOML (`save_spec`), the gains as ros2_control (`export`)."""
        from pidrobust.control.laws import ROS_DISTROS

        self._save_name = w.Text(value="tuned", description="save as", style=style, layout=w.Layout(width="22em"))
        self._save_distro = w.Dropdown(
            options=ROS_DISTROS, value="jazzy", description="ROS\u00a02", layout=w.Layout(width="12em")
        )
        spec_button = w.Button(description="Save spec (TOML)", icon="save", layout=w.Layout(width="auto"))
        export_button = w.Button(description="Export gains (ros2_control)", icon="save", layout=w.Layout(width="auto"))
        spec_button.on_click(lambda _: self._save_clicked("spec"))
        export_button.on_click(lambda _: self._save_clicked("export"))
        self._buttons = {"spec": spec_button, "export": export_button}
        self._saved = w.HTML()
        row = w.Box(
            [self._save_name, spec_button, self._save_distro, export_button],
            layout=w.Layout(display="flex", flex_flow="row wrap", align_items="center", grid_gap="0.5em"),
        )
        return w.VBox([row, self._saved])

    def _save_clicked(self, kind: str) -> None:
        """A Save button: write ``<name>.toml`` or ``<name>-ros2-control.yaml`` (the kernel's working
        directory) and say what was written, or why not."""
        stem = self._save_name.value.strip() or "tuned"
        try:
            with self._run_lock:
                if kind == "spec":
                    path = self.save_spec(f"{stem}.toml")
                    text = f"wrote {path} (run it: pidrobust simulate --spec {path})"
                else:
                    path = f"{stem}-ros2-control.yaml"
                    export = self.export(path, ros_distro=self._save_distro.value)
                    errors = ", ".join(
                        f"{n} {a:.3g} / {f:.3g}"
                        for n, a, f in zip(export.joint_names, export.as_exported, export.full_law, strict=True)
                    )
                    text = (
                        f"wrote {path}: pid_controller of ROS 2 {export.distro}; max |e| as exported / "
                        f"full law: {errors}"
                    )
            self._saved.value = f"<div>{html.escape(text)}</div>"
        except (PidRobustError, OSError) as exc:
            self._saved.value = f'<div style="color: #b00020">not saved: {html.escape(str(exc))}</div>'

    @property
    def sliders(self) -> dict:
        """The setting name -> its widget (moving one re-runs, as the user's hand does)."""
        return dict(self._sliders)

    def _shown(self, name: str):
        """What the slider of ``name`` shows for the selected joint (or joint 1 for all joints)."""
        value = self._values[name]
        if isinstance(value, np.ndarray):
            j = self._joint()
            return float(value[0 if j is None else j])
        return value

    def _sync_sliders(self) -> None:
        """Show the current settings on the sliders without triggering runs."""
        self._syncing = True
        try:
            for name, slider in self._sliders.items():
                value = self._shown(name)
                if hasattr(slider, "base"):  # a log slider: widen its range to hold the value
                    exponent = math.log10(value)
                    slider.min, slider.max = min(slider.min, exponent), max(slider.max, exponent)
                elif name in ("payload_kg", "disturbance"):
                    slider.min, slider.max = min(slider.min, value), max(slider.max, value)
                if name == "control_period":
                    value = min(slider.options, key=lambda x: abs(x[1] - value))[1]
                if slider.value != value:
                    slider.value = value
            self._sliders["friction_level"].disabled = self._values["friction"] == "none"
        finally:
            self._syncing = False

    def _joint_changed(self) -> None:
        self._sync_sliders()
        if self.result is not None:
            with self._run_lock:
                self._image.value = self._draw_figure()
                self._metrics.value = self.metrics_html()

    def _moved(self, name: str, value) -> None:
        """A slider moved: queue the value for the worker (coalesced with other moves)."""
        if self._syncing:
            return
        j = self._joint()
        if isinstance(self._values.get(name), np.ndarray) and j is not None:
            with self._pending_lock:
                base = self._pending.get(name, self._values[name])
            arr = np.array(base, dtype=float)
            arr[j] = float(value)
            value = arr
        with self._pending_lock:
            self._pending[name] = value
            self._idle.clear()
        self._wake.set()
        if self._worker is None or not self._worker.is_alive():
            self._worker = threading.Thread(target=self._work, name="pidrobust-tuner", daemon=True)
            self._worker.start()

    def _work(self) -> None:
        while True:
            self._wake.wait()
            with self._run_lock:
                with self._pending_lock:
                    self._wake.clear()
                    pending, self._pending = self._pending, {}
                if pending:
                    try:
                        self._apply(self._merged(pending))
                    except Exception as exc:  # noqa: BLE001 - shown in the widget, never lost in a thread
                        self._fail(exc)
                with self._pending_lock:
                    if not self._pending:
                        self._idle.set()

    def wait(self, timeout: float | None = None) -> bool:
        """Wait until the slider moves queued so far have run; False on timeout."""
        return self._idle.wait(timeout)

    # ------------------------------------------------------------------ display
    def static_html(self) -> str:
        """The tuner's current state as static HTML: status, metrics table, the figure (PNG) and
        the Meshcat view (what a saved notebook or the documentation site shows)."""
        parts = [self._status.value, self._metrics.value]
        if self.result is not None:
            png = base64.b64encode(self._png).decode("ascii")
            parts.append(
                f'<img src="data:image/png;base64,{png}" alt="tracking error and torque" style="max-width: 640px">'
            )
        if self.view is not None and self.result is not None:  # the recorded scene: plays without a server
            parts.append(self.view.snapshot()._repr_html_())
        return '<div class="pidrobust-tuner">' + "".join(parts) + "</div>"

    def _repr_mimebundle_(self, include=None, exclude=None):
        bundle = self.widget._repr_mimebundle_(include=include, exclude=exclude) or {}
        bundle = dict(bundle)
        bundle["text/html"] = self.static_html()
        if self.result is not None:
            bundle["image/png"] = base64.b64encode(self._png).decode("ascii")
        bundle["text/plain"] = repr(self)
        return bundle

    def __repr__(self) -> str:
        return f"Tuner({self.robot.name!r}, {self.controller_name!r}, runs={self.runs}, {self.status or 'not run'})"


def _unbroken(text: str) -> str:
    """``text`` with its unit kept whole: no line break before ``[`` or inside ``[...]`` (non-breaking spaces)."""
    head, bracket, unit = text.partition(" [")
    return head + ("\u00a0[" + unit.replace(" ", "\u00a0") if bracket else "")


#: Slider labels: the laws' gains and the tuner's settings (units in brackets, never split: `_unbroken`).
_LABELS = {
    name: _unbroken(text)
    for name, text in {
        "gamma": "γ",
        "m_hat": "m̂ [kg m²]",
        "kp": "kp [1/s²]",
        "kv": "kv [1/s]",
        "Kp": "Kp [N m/rad]",
        "Ki": "Ki [N m/(rad s)]",
        "Kd": "Kd [N m s/rad]",
        "control_period": "control period",
        "friction": "friction",
        "friction_level": "Coulomb [N m]",
        "payload_kg": "payload [kg]",
        "disturbance": "Td [N m]",
    }.items()
}


def _short(values) -> str:
    arr = np.atleast_1d(np.asarray(values, dtype=float))
    if np.all(arr == arr[0]):
        return f"{arr[0]:.4g}"
    return "(" + ", ".join(f"{x:.3g}" for x in arr) + ")"


def _total_mass(robot) -> float:
    return float(sum(inertia.mass for inertia in robot.model.inertias))
