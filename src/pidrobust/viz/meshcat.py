"""Meshcat view of a robot: a configuration, or a `Result` as an animation.

The animation is a Meshcat animation (play / pause / scrub / time scale in the viewer's
"Animations" panel) of

- the simulated arm ``q`` (the robot's own colours),
- a translucent ghost of the reference ``q_ref``,
- the end-effector paths, reference and actual, with a marker moving along each.

Where it is shown:

- ``MeshcatView(robot)`` records the scene in this process: `MeshcatView.save_html`
  writes one self-contained HTML file that plays offline (no server, no network), and in a
  notebook the view appears inline (an ``<iframe srcdoc>`` of that page).
- ``MeshcatView(robot, live=True)`` also serves it from a loopback-only Meshcat server
  (`MeshcatServer`, 127.0.0.1, dies with this process);
  `MeshcatView.url` is the page, and a notebook shows an iframe of it.

Mesh robots (example-robot-data) are sent as the triangles Pinocchio already loaded, not as
``.dae`` / ``.stl`` files: meshcat 0.3.2 mangles UR5's ``.dae`` and shows its ``.stl`` black.

Units: configurations [rad or m], shape (nq,); positions [m]; time [s].
"""

from __future__ import annotations

import math
import os
import warnings
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from pidrobust._files import atomic_write
from pidrobust.exceptions import DimensionError, ParameterError, RobotLoadError, ViewerError
from pidrobust.model.loader import load_robot
from pidrobust.model.robot import Robot
from pidrobust.sim.result import Result
from pidrobust.viz._server import DEFAULT_PORT, MeshcatServer
from pidrobust.viz._window import LiveWindow, RecordingWindow

#: Default viewing direction (from the scene centre towards the camera), world frame.
DEFAULT_VIEW_DIRECTION = (0.55, -1.6, 0.55)
#: Ghost (reference) colour, RGBA in [0, 1].
GHOST_RGBA = (1.0, 0.55, 0.1, 0.25)
#: The ghost is drawn this much larger, so that it encloses the arm instead of flickering
#: through it where the two coincide (perfect tracking).
GHOST_INFLATION = 1.015
#: Path colours (0xRRGGBB): actual end-effector path, reference path.
ACTUAL_PATH_COLOR = 0x1F77B4
REFERENCE_PATH_COLOR = 0xFF7F0E
_CAMERA_FOV_DEG = 75.0  # meshcat's default perspective camera
_ROBOT_NODE = "robot"
_GHOST_NODE = "reference"
_PATHS_NODE = "paths"


def _require_meshcat():
    """Import meshcat and Pinocchio's Meshcat visualizer, or say how to install them."""
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", DeprecationWarning)  # zmq.eventloop.ioloop
            import meshcat
            import meshcat.animation
            import meshcat.geometry
            from pinocchio.visualize import MeshcatVisualizer
    except ImportError as exc:
        raise ViewerError(
            f"the Meshcat view needs the meshcat package ({exc}); install it with: pip install meshcat"
        ) from None
    return meshcat, MeshcatVisualizer


# ---------------------------------------------------------------------- geometry
def _search_dirs(robot: Robot, package_dirs: Sequence[str | os.PathLike]) -> list[str]:
    """Directories for ``package://`` mesh paths: the robot's, their parents, the caller's."""
    dirs: list[str] = [str(d) for d in package_dirs]
    for d in robot.description.package_dirs:
        dirs += [str(d), str(Path(d).parent)]  # package://<pkg>/... needs the directory above <pkg>
    if robot.description.urdf_path:
        dirs.append(str(Path(robot.description.urdf_path).resolve().parent))
    return list(dict.fromkeys(dirs))


def visual_model(robot: Robot, *, mesh_files: bool = False, package_dirs: Sequence[str | os.PathLike] = ()):
    """The robot's visual geometry (``pinocchio.GeometryModel``) built from its URDF.

    Args:
        robot: the robot (its ``description`` holds the URDF and the mesh directories).
        mesh_files: keep mesh file paths (meshcat loads ``.dae`` / ``.stl`` / ``.obj`` itself);
            default False: send the triangles Pinocchio loaded, scale already applied.
        package_dirs: extra directories to resolve ``package://`` mesh paths.

    Raises:
        RobotLoadError: a mesh cannot be found or read.
    """
    import pinocchio as pin

    dirs = _search_dirs(robot, package_dirs)
    try:
        geom = pin.buildGeomFromUrdfString(
            robot.model, robot.description.urdf_xml, pin.GeometryType.VISUAL, package_dirs=dirs
        )
    except (ValueError, RuntimeError) as exc:
        raise RobotLoadError(
            f"robot {robot.name!r}: cannot load its visual geometry ({exc}); meshes were looked up in "
            f"{dirs}: pass package_dirs=[...] with the directory that holds the mesh package"
        ) from None
    if not mesh_files:
        for obj in geom.geometryObjects:
            if obj.meshPath:
                obj.meshPath = ""  # Pinocchio then sends the loaded triangles
                obj.meshScale = np.ones(3)  # the loaded vertices are already scaled
    return geom


class _Kinematics:
    """World placements of a robot's visual objects and frames, with its own ``Data``."""

    def __init__(self, robot: Robot, geom):
        import pinocchio as pin

        self._pin = pin
        self.model = robot.model
        self.data = robot.model.createData()
        self.geom = geom
        self.geom_data = geom.createData()
        self._cache: dict = {}  # the last few poses and paths, by configurations (read-only results)

    def placements(self, q: np.ndarray) -> list[np.ndarray]:
        """Homogeneous transform (4, 4) of each visual object at ``q``, mesh scale excluded."""
        pin = self._pin
        pin.forwardKinematics(self.model, self.data, q)
        pin.updateGeometryPlacements(self.model, self.data, self.geom, self.geom_data)
        return [self.geom_data.oMg[i].homogeneous for i in range(self.geom.ngeoms)]

    def _memo(self, key, compute):
        """``compute()`` once per key among the last few (a tuner's reference: the same at each run)."""
        if key not in self._cache:
            if len(self._cache) >= 8:
                self._cache.pop(next(iter(self._cache)))
            value = compute()
            for array in value if isinstance(value, tuple) else (value,):
                array.flags.writeable = False  # shared by the calls that hit the cache
            self._cache[key] = value
        return self._cache[key]

    def poses(self, qs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Positions (F, G, 3) [m] and quaternions (F, G, 4) (x, y, z, w) of G visuals over F configs."""
        return self._memo(("poses", qs.shape, qs.tobytes()), lambda: self._poses(qs))

    def _poses(self, qs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        pin = self._pin
        F, G = qs.shape[0], self.geom.ngeoms
        pos, quat = np.empty((F, G, 3)), np.empty((F, G, 4))
        for k, q in enumerate(qs):
            pin.forwardKinematics(self.model, self.data, q)
            pin.updateGeometryPlacements(self.model, self.data, self.geom, self.geom_data)
            for i in range(G):
                M = self.geom_data.oMg[i]
                pos[k, i] = M.translation
                quat[k, i] = pin.Quaternion(M.rotation).coeffs()
        return pos, quat

    def frame_positions(self, qs: np.ndarray) -> np.ndarray:
        """World positions (F * n_frames, 3) [m] of every frame over F configs (to frame a camera)."""
        pin = self._pin
        out = []
        for q in qs:
            pin.framesForwardKinematics(self.model, self.data, q)
            out.extend(np.array(f.translation) for f in self.data.oMf)
        return np.array(out)

    def frame_path(self, qs: np.ndarray, frame_id: int) -> np.ndarray:
        """World positions (F, 3) [m] of one frame over F configs."""
        return self._memo(("path", frame_id, qs.shape, qs.tobytes()), lambda: self._frame_path(qs, frame_id))

    def _frame_path(self, qs: np.ndarray, frame_id: int) -> np.ndarray:
        pin = self._pin
        out = np.empty((qs.shape[0], 3))
        for k, q in enumerate(qs):
            pin.forwardKinematics(self.model, self.data, q)
            out[k] = pin.updateFramePlacement(self.model, self.data, frame_id).translation
        return out


def tip_frame_id(robot: Robot) -> int:
    """Index of the frame at the tip of the chain (`pidrobust.model.robot.Robot.end_effector_frame`)."""
    return robot.frame_id(robot.end_effector_frame)


# ---------------------------------------------------------------------- inline HTML
class InlineHTML:
    """HTML that a notebook shows inline (``_repr_html_``): an iframe of a page or of a URL.

    Attributes:
        html: the page (for ``srcdoc``) or ``None``; url: the page's address or ``None``.
        height: iframe height [px].
    """

    def __init__(self, html: str | None = None, url: str | None = None, height: int = 480):
        self.html, self.url, self.height = html, url, int(height)

    def _repr_html_(self) -> str:
        import html as html_lib

        if self.url is not None:
            source = f'src="{html_lib.escape(self.url, quote=True)}"'
        else:
            source = f'srcdoc="{html_lib.escape(self.html or "", quote=True)}"'
        return (
            f'<div style="height: {self.height}px; width: 100%; resize: vertical; overflow: hidden">'
            f'<iframe {source} style="width: 100%; height: 100%; border: none" '
            'title="pidrobust Meshcat view"></iframe></div>'
        )


# ---------------------------------------------------------------------- the view
class MeshcatView:
    """A Meshcat scene of one robot.

    Args:
        robot: a `Robot` or a source for `load_robot`
            (``"paper"``, ``"ur5"``, a URDF path).
        live: also serve the scene from a loopback-only Meshcat server (see `url`).
        port: first port the live server tries (the next ones while taken; 0: any free port).
        server: a running `MeshcatServer` to use (implies live;
            the view does not close it).
        mesh_files: let meshcat load mesh files itself (default: send Pinocchio's triangles).
        package_dirs: extra directories to resolve ``package://`` mesh paths.
        height: height of the inline notebook view [px].

    Use `show` for a configuration, `animate` for a result, `save_html` to
    export; `close` (or ``with``) stops an owned server.
    """

    def __init__(
        self,
        robot: Robot | str | os.PathLike,
        *,
        live: bool = False,
        port: int = DEFAULT_PORT,
        server: MeshcatServer | None = None,
        mesh_files: bool = False,
        package_dirs: Sequence[str | os.PathLike] = (),
        height: int = 480,
    ):
        meshcat, self._Visualizer = _require_meshcat()
        self._mg = meshcat.geometry
        self._manim = meshcat.animation
        self.robot = robot if isinstance(robot, Robot) else load_robot(robot)
        self.height = int(height)
        self._geom = visual_model(self.robot, mesh_files=mesh_files, package_dirs=package_dirs)
        self._kin = _Kinematics(self.robot, self._geom)
        self._owns_server = False
        self.server: MeshcatServer | None = None
        if server is not None or live:
            self.server = server if server is not None else MeshcatServer(port)
            self._owns_server = server is None
            try:
                window = LiveWindow(self.server.zmq_url, self.server.web_url)
            except BaseException:
                self.close()
                raise
        else:
            window = RecordingWindow()
        self._window = window
        self.vis = meshcat.Visualizer(window=window)
        self._viz_robot = None
        self._viz_ghost = None
        self._camera_set = False
        self._drawn: dict = {}  # path lines and marker sizes the viewer holds (sent again only when changed)
        self._grid_height = 0.0  # [m], world z of the floor grid
        self.duration: float | None = None  # [s] of the last animation
        self.vis.delete()  # a shared server may hold an older scene

    # ------------------------------------------------------------------ properties
    @property
    def url(self) -> str | None:
        """The live viewer page (``http://127.0.0.1:<port>/static/``), ``None`` when recorded only."""
        return self._window.web_url

    @property
    def node_names(self) -> list[str]:
        """Meshcat paths of the robot's visual objects (relative to ``/meshcat``)."""
        return [f"{_ROBOT_NODE}/visuals/{o.name}" for o in self._geom.geometryObjects]

    def __repr__(self) -> str:
        where = self.url or "recorded in this process"
        return f"MeshcatView({self.robot.name!r}, {where})"

    # ------------------------------------------------------------------ scene setup
    def _pinocchio_visualizer(self, root: str, color):
        viz = self._Visualizer(self.robot.model, None, self._geom, data=self.robot.model.createData())
        viz.initViewer(viewer=self.vis, loadModel=False)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", UserWarning)  # unsupported geometry: skipped, as Pinocchio does
            viz.loadViewerModel(rootNodeName=root, visual_color=color)
        return viz

    def _ensure_robot(self, qs: np.ndarray) -> None:
        if not self._camera_set:  # the camera goes first: the viewer applies commands in order
            self._frame_camera(qs)
        if self._viz_robot is None:
            self._viz_robot = self._pinocchio_visualizer(_ROBOT_NODE, None)

    def _frame_camera(self, qs: np.ndarray) -> None:
        stride = max(1, qs.shape[0] // 200)
        points = np.vstack([self._kin.frame_positions(qs[::stride]), np.zeros((1, 3))])
        lo, hi = points.min(axis=0), points.max(axis=0)
        center = (lo + hi) / 2
        radius = float(np.linalg.norm(points - center, axis=1).max()) + 0.15
        direction = np.asarray(DEFAULT_VIEW_DIRECTION, dtype=float)
        direction /= np.linalg.norm(direction)
        distance = radius / math.sin(math.radians(_CAMERA_FOV_DEG / 2))
        # An arm that hangs below its base (the paper's) gets the floor grid under its lowest point.
        self._grid_height = float(lo[2]) - 0.05 if center[2] < 0 else 0.0
        self.set_camera(eye=center + distance * direction, target=center)

    def set_camera(self, eye, target) -> MeshcatView:
        """Place the camera at ``eye`` looking at ``target`` (orbit centre), both world [m], shape (3,).

        meshcat 0.3.2's orbit controls always look at and turn about the viewer's origin, and
        Pinocchio's camera helpers fail with it; so the scene (robot, grid, axes) is shifted by
        ``-target`` and the camera (``/Cameras/default/rotated/<object>``) placed at
        ``eye - target``. The floor grid keeps its height in the world.
        """
        eye, target = np.asarray(eye, dtype=float), np.asarray(target, dtype=float)
        if eye.shape != (3,) or target.shape != (3,) or not (np.all(np.isfinite(eye)) and np.all(np.isfinite(target))):
            raise DimensionError(f"eye and target must be three finite numbers [m], got {eye!r} and {target!r}")
        if np.allclose(eye, target):
            raise ParameterError("the camera eye and target must differ")
        shift = np.eye(4)
        shift[:3, 3] = -target
        d = eye - target  # the camera node is rotated +90 deg about x (three.js is y-up): (x, y, z) -> (x, z, -y)
        self.vis["/Cameras/default/rotated/<object>"].set_property("position", [float(d[0]), float(d[2]), float(-d[1])])
        self.vis["/meshcat"].set_transform(shift)
        self.vis["/Axes"].set_transform(shift)
        shift[2, 3] += self._grid_height
        self.vis["/Grid"].set_transform(shift)
        self._camera_set = True
        return self

    def _check_q(self, q, name: str = "q") -> np.ndarray:
        q = np.asarray(q, dtype=float)
        if q.shape != (self.robot.nq,) or not np.all(np.isfinite(q)):
            raise DimensionError(
                f"{name} must be {self.robot.nq} finite numbers for robot {self.robot.name!r} (nq = "
                f"{self.robot.nq}), got shape {q.shape}"
            )
        return q

    def _place(self, root: str, q: np.ndarray, skip=()) -> None:
        inflate = GHOST_INFLATION if root == _GHOST_NODE else 1.0
        for obj, T in zip(self._geom.geometryObjects, self._kin.placements(q), strict=True):
            if obj.name in skip:
                continue
            S = np.diag(np.append(inflate * np.asarray(obj.meshScale, dtype=float), 1.0))
            self.vis[f"{root}/visuals/{obj.name}"].set_transform(T @ S)

    # ------------------------------------------------------------------ public API
    def show(self, q=None) -> MeshcatView:
        """Show the robot at configuration ``q`` (default its home), shape (nq,); stops any animation."""
        q = self.robot.q_home if q is None else self._check_q(q)
        self._ensure_robot(q[None, :])
        self.vis.set_animation(self._manim.Animation(), play=False)
        self.vis[_GHOST_NODE].set_property("visible", False)
        self.vis[_PATHS_NODE].set_property("visible", False)
        self._place(_ROBOT_NODE, q)
        return self

    def animate(
        self,
        result: Result,
        *,
        speed: float = 1.0,
        ghost: bool = True,
        paths: bool = True,
        play: bool = True,
        repetitions: int = 1,
        fps: float = 30.0,
        max_frames: int = 1500,
        frame: str | None = None,
        keep_camera: bool = False,
        path_points: int = 4000,
    ) -> MeshcatView:
        """Animate a simulation result.

        On a view that already shows this robot only the new animation is sent (its tracks, the
        paths that changed, the first pose): the geometry went with the first call.

        Args:
            result: a `Result` of this robot (``q`` of shape (T, nq)).
            speed: playback speed, > 0 (1: real time, 0.5: half speed); the viewer's
                ``timeScale`` scales it further.
            ghost: show the reference ``q_ref`` as a translucent arm.
            paths: draw the end-effector paths (reference and actual) with moving markers.
            play: start playing when the page loads.
            repetitions: how many times it plays, >= 1.
            fps: keyframes per second of animation time, > 0 (the viewer interpolates between).
            max_frames: cap on keyframes; longer results are sampled more coarsely.
            frame: the end-effector frame of the paths (default `tip_frame_id`).
            keep_camera: leave the camera where it is (where the user turned it) instead of
                framing the whole motion; the first call on a view frames it anyway.
            path_points: most points of each end-effector path line, >= 2.

        Returns:
            self. The animation lasts ``(t[-1] - t[0]) / speed`` seconds.
        """
        t, q, q_ref = self._check_result(result)
        speed, fps = _positive(speed, "speed"), _positive(fps, "fps")
        if not isinstance(repetitions, int) or repetitions < 1:
            raise ParameterError(f"repetitions must be an integer >= 1, got {repetitions!r}")
        for name, value in (("max_frames", max_frames), ("path_points", path_points)):
            if not isinstance(value, int) or isinstance(value, bool) or value < 2:
                raise ParameterError(f"{name} must be an integer >= 2, got {value!r}")
        frame_id = self.robot.frame_id(frame) if frame is not None else tip_frame_id(self.robot)

        idx = _keyframe_indices(t, speed, fps, max_frames)
        times = ((t[idx] - t[0]) / speed * fps).tolist()  # frame numbers; the viewer divides by fps
        if not keep_camera:
            self._camera_set = False  # frame the whole motion, reference included
        self._ensure_robot(np.vstack([q[idx], q_ref[idx]]) if ghost else q[idx])
        anim = self._manim.Animation(default_framerate=fps)
        # a playing animation poses what it moves from its first frame: only the rest is placed
        moved = self._add_arm_tracks(anim, _ROBOT_NODE, q[idx], times)
        self._place(_ROBOT_NODE, q[idx[0]], skip=moved if play else ())
        if ghost:
            if self._viz_ghost is None:
                self._viz_ghost = self._pinocchio_visualizer(_GHOST_NODE, list(GHOST_RGBA))
            moved = self._add_arm_tracks(anim, _GHOST_NODE, q_ref[idx], times)
            self._place(_GHOST_NODE, q_ref[idx[0]], skip=moved if play else ())
        self.vis[_GHOST_NODE].set_property("visible", bool(ghost))
        if paths:
            self._draw_paths(anim, (t, q, q_ref), idx, times, frame_id, path_points)
        self.vis[_PATHS_NODE].set_property("visible", bool(paths))
        self.vis.set_animation(anim, play=bool(play), repetitions=repetitions)
        self.duration = (float(t[idx[-1]]) - float(t[0])) / speed
        return self

    def _check_result(self, result: Result) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        if not isinstance(result, Result):
            raise ParameterError(f"result must be a pidrobust Result (see Result.load), got {type(result).__name__}")
        t = np.asarray(result.t, dtype=float)
        q, q_ref = np.asarray(result.q, dtype=float), np.asarray(result.q_ref, dtype=float)
        nq = self.robot.nq
        if q.ndim != 2 or q.shape[1] != nq or q_ref.shape != q.shape or t.shape != (q.shape[0],):
            raise DimensionError(
                f"the result does not fit robot {self.robot.name!r} (nq = {nq}): t {t.shape}, q {q.shape}, "
                f"q_ref {q_ref.shape}; it was run on {result.settings.get('plant', '?')!r}"
            )
        if t.shape[0] < 2:
            raise ParameterError("the result needs at least 2 samples to animate; use show(q) for one")
        if not (np.all(np.isfinite(q)) and np.all(np.isfinite(q_ref)) and np.all(np.diff(t) > 0)):
            raise ParameterError("the result has non-finite q / q_ref or times that do not increase")
        return t, q, q_ref

    def _add_arm_tracks(self, anim, root: str, qs: np.ndarray, times: list[float]) -> set[str]:
        """One clip per visual object that moves (a base that stays put keeps its placed pose); returns
        the names of those that move."""
        pos, quat = self._kin.poses(qs)
        moved = set()
        for i, obj in enumerate(self._geom.geometryObjects):
            if np.all(pos[:, i] == pos[0, i]) and np.all(quat[:, i] == quat[0, i]):
                continue
            moved.add(obj.name)
            path = self.vis[f"{root}/visuals/{obj.name}"].path
            self._add_clip(anim, path, times, position=pos[:, i], quaternion=quat[:, i])
        return moved

    def _add_clip(self, anim, path, times, position, quaternion=None) -> None:
        m = self._manim
        tracks = {"position": m.AnimationTrack("position", "vector3", list(times), position.tolist())}
        if quaternion is not None:
            tracks["quaternion"] = m.AnimationTrack("quaternion", "quaternion", list(times), quaternion.tolist())
        anim.clips[path] = m.AnimationClip(tracks=tracks, fps=anim.default_framerate)

    def _draw_paths(self, anim, signals, idx, times, frame_id, path_points: int) -> None:
        """The end-effector paths (lines, sent again only when they changed) and their markers' clips."""
        mg = self._mg
        t, q, q_ref = signals
        dense = np.linspace(0, t.shape[0] - 1, min(t.shape[0], path_points)).astype(int)
        size = max(0.01, 0.025 * self._scene_scale())
        for name, qs, color in (("actual", q, ACTUAL_PATH_COLOR), ("reference", q_ref, REFERENCE_PATH_COLOR)):
            points = self._kin.frame_path(qs[dense], frame_id).T.astype(np.float32)
            node = self.vis[f"{_PATHS_NODE}/{name}"]
            marker = node["marker"]
            if self._drawn.get(name) is None or not np.array_equal(self._drawn[name], points):
                node["line"].set_object(
                    mg.Line(mg.PointsGeometry(points), mg.LineBasicMaterial(color=color, linewidth=2))
                )
                self._drawn[name] = points
            if self._drawn.get(f"{name} marker") != size:
                marker.set_object(mg.Sphere(size), mg.MeshLambertMaterial(color=color))
                self._drawn[f"{name} marker"] = size
            tips = self._kin.frame_path(qs[idx], frame_id)
            T = np.eye(4)
            T[:3, 3] = tips[0]
            marker.set_transform(T)
            self._add_clip(anim, marker.path, times, position=tips)

    def _scene_scale(self) -> float:
        points = self._kin.frame_positions(self.robot.q_home[None, :])
        return float(max(np.ptp(points, axis=0).max(), 0.1))

    # ------------------------------------------------------------------ output
    def static_html(self) -> str:
        """The scene as one self-contained HTML page (viewer inlined; plays offline)."""
        return self._window.get_scene()

    def save_html(self, path: str | os.PathLike) -> Path:
        """Write `static_html` to ``path`` atomically (temporary file, then rename); returns it."""
        path = Path(path)
        page = self.static_html()
        atomic_write(path, lambda f: f.write(page))
        return path

    def snapshot(self, height: int | None = None) -> InlineHTML:
        """An inline notebook view of the current scene as a static page (works with remote kernels)."""
        return InlineHTML(html=self.static_html(), height=height or self.height)

    def inline(self, height: int | None = None) -> InlineHTML:
        """The inline notebook view: an iframe of `url` when live, else `snapshot`."""
        if self.url is not None:
            return InlineHTML(url=self.url, height=height or self.height)
        return self.snapshot(height)

    def open(self) -> MeshcatView:
        """Open `url` in the default web browser (live views only)."""
        if self.url is None:
            raise ViewerError("this view is recorded only; use MeshcatView(robot, live=True) or save_html()")
        import webbrowser

        webbrowser.open(self.url, new=2)
        return self

    def _repr_html_(self) -> str:
        return self.inline()._repr_html_()

    def close(self) -> None:
        """Close the connection and stop the server this view started; safe to call twice."""
        window = getattr(self, "_window", None)
        if window is not None:
            window.close()
        if self._owns_server and self.server is not None:
            self.server.close()

    def __enter__(self) -> MeshcatView:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def _positive(value, name: str) -> float:
    try:
        value = float(value)
    except (TypeError, ValueError):
        raise ParameterError(f"{name} must be a number > 0, got {value!r}") from None
    if not math.isfinite(value) or value <= 0:
        raise ParameterError(f"{name} must be a finite number > 0, got {value!r}")
    return value


def _keyframe_indices(t: np.ndarray, speed: float, fps: float, max_frames: int) -> np.ndarray:
    """Indices of the samples used as keyframes: about ``fps`` per second of animation time."""
    T = t.shape[0]
    interval = float(np.median(np.diff(t)))  # [s] of simulated time between samples
    stride = max(1, round(speed / (fps * interval)), math.ceil((T - 1) / (max_frames - 1)))
    idx = np.arange(0, T, stride)
    if idx[-1] != T - 1:
        idx = np.append(idx, T - 1)
    return idx


# ---------------------------------------------------------------------- functions
def show(robot: Robot | str | os.PathLike, q=None, **view_options) -> MeshcatView:
    """A `MeshcatView` of ``robot`` at ``q`` (default its home), shape (nq,)."""
    return MeshcatView(robot, **view_options).show(q)


def animate(result: Result, robot: Robot | str | os.PathLike, *, speed: float = 1.0, **options) -> MeshcatView:
    """A `MeshcatView` animating ``result`` on ``robot`` at ``speed`` (1: real time).

    ``options`` go to `MeshcatView` (``live``, ``port``, ...) or `MeshcatView.animate`
    (``ghost``, ``paths``, ``play``, ...).
    """
    view_keys = {"live", "port", "server", "mesh_files", "package_dirs", "height"}
    view = MeshcatView(robot, **{k: v for k, v in options.items() if k in view_keys})
    return view.animate(result, speed=speed, **{k: v for k, v in options.items() if k not in view_keys})


def export_html(
    path: str | os.PathLike,
    robot: Robot | str | os.PathLike,
    result: Result | None = None,
    q=None,
    **options,
) -> Path:
    """Write a self-contained HTML file of ``result`` animated on ``robot`` (or of ``robot`` at ``q``).

    Nothing is served: the scene is recorded in this process. Returns the path.
    """
    if result is not None and q is not None:
        raise ParameterError("give either a result to animate or a configuration q, not both")
    if result is None:
        view = show(robot, q, **options)
    else:
        view = animate(result, robot, **options)
    return view.save_html(path)
