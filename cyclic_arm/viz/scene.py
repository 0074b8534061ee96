"""The 3-D scene of a run: arm meshes, joint-point markers, frame traces, camera.

:class:`CycleScene` draws into any ``meshcat.Visualizer`` (a live server or the
offline :class:`~cyclic_arm.viz.recorder.SceneRecorder`) and places the arm with
:meth:`CycleScene.show`, either directly or into one frame of a meshcat animation.
It reads the robot for meshes and forward kinematics and the clips for the motion;
it never touches the simulator.
"""

from __future__ import annotations

import io
import sys
import warnings
from collections.abc import Sequence
from typing import TYPE_CHECKING

import meshcat
import meshcat.geometry as mg
import meshcat.transformations as mtf
import numpy as np

from ..errors import ConfigError
from ..results import Results
from ..robot import Robot
from ..robot.visuals import MeshFallbackWarning
from .clips import CycleClip
from .overlay import ConstraintOverlay, frame_with_axis

if TYPE_CHECKING:
    import pinocchio as pin

__all__ = [
    "POINT_COLORS",
    "CycleScene",
    "arm_geometry",
    "camera_offset",
    "default_trace_frames",
    "is_tree",
    "leaf_frames",
    "marker_points",
    "scene_key",
]

#: Colours of points 1, 2, 3, … (matplotlib's tab10, as in the plots).
POINT_COLORS = (0x1F77B4, 0xFF7F0E, 0x2CA02C, 0xD62728, 0x9467BD, 0x8C564B, 0xE377C2, 0x7F7F7F)
_FIRST, _LAST = np.array([0.85, 0.15, 0.1]), np.array([0.1, 0.6, 0.2])  # trace colours, first → last cycle

ROOT = "cyclic_arm"

#: The own properties of JavaScript's ``Object.prototype`` (ECMAScript and its Annex B),
#: which every plain object inherits. meshcat's page keeps a scene node's children, and
#: dat.gui its folders, in plain objects keyed by path component, and takes any value found
#: under a key for an existing node: a component named ``__proto__`` or ``constructor`` finds
#: Object.prototype or the Object function instead, and the page stops (``n.find is not a
#: function``).
JS_OBJECT_KEYS = frozenset({
    "__proto__", "__defineGetter__", "__defineSetter__", "__lookupGetter__", "__lookupSetter__",
    "constructor", "hasOwnProperty", "isPrototypeOf", "propertyIsEnumerable", "toLocaleString",
    "toString", "valueOf",
})


def scene_key(name: str) -> str:
    """A name from a URDF (a frame's, a geometry's) as one meshcat path component the page can key by.

    A ``/`` becomes ``_`` (meshcat splits paths at ``/``). A name that is one of
    :data:`JS_OBJECT_KEYS` followed by zero or more ``~`` gets one more ``~``: the result is
    never an inherited property of a JavaScript object, and two different names without a
    ``/`` never meet (``constructor`` becomes ``constructor~``, ``constructor~`` becomes
    ``constructor~~``). Every other name is kept as it is.
    """
    key = str(name).replace("/", "_")
    return key + "~" if key.rstrip("~") in JS_OBJECT_KEYS else key

#: Stand-in warnings already printed by this process: a run drawn twice (``--html`` and
#: ``--viz``) says once what it drew instead of its meshes.
_REPORTED: set[str] = set()


def arm_geometry(robot: Robot) -> tuple[pin.GeometryModel, MeshFallbackWarning | None]:
    """The geometry the arm is drawn with, and the warning of a stand-in for missing meshes (None: its own).

    A stand-in (collision geometry or shapes, see :mod:`~cyclic_arm.robot.visuals`) is
    reported as one ``warning: ...`` line on stderr, once per process and message, rather
    than as Python's two-line warning; any other warning is passed on as it came.
    """
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", MeshFallbackWarning)
        geom = robot.visual_model()
    fallback = None
    for w in caught:
        if isinstance(w.message, MeshFallbackWarning):
            fallback = w.message
            text = " ".join(str(w.message).split())  # one line, whatever the paths hold
            if text not in _REPORTED:
                _REPORTED.add(text)
                sys.stderr.write(f"warning: {text}\n")
                sys.stderr.flush()
        else:  # not ours to silence
            warnings.warn_explicit(w.message, w.category, w.filename, w.lineno)
    return geom, fallback


def marker_points(res: Results) -> np.ndarray:
    """(r, n) the joint points the markers are drawn at [rad].

    On a surface these are ``res.joint_points``, the points projected onto it, which is
    where the arm comes to rest; the first n entries of the targets z_k^d are the
    unprojected request and lie off the surface. Results without joint points (saved by
    an older version) fall back to the targets.
    """
    if res.joint_points is not None:
        return np.asarray(res.joint_points, float).reshape(res.r, -1)
    return np.asarray(res.targets, float)[:, : res.nv]


def _parent_frame(frame) -> int:
    """Index of a Pinocchio frame's parent frame (``parentFrame`` since Pinocchio 3, ``previousFrame`` before)."""
    return int(frame.parentFrame if hasattr(frame, "parentFrame") else frame.previousFrame)


def is_tree(robot: Robot) -> bool:
    """Whether the arm's joints branch (some joint carries two or more child joints)."""
    parents = list(robot.model.parents)[1:]  # joint 0 is the universe
    return any(parents.count(j) > 1 for j in set(parents))


def leaf_frames(robot: Robot) -> list[str]:
    """The frames at the tips of the kinematic tree, in model order.

    A leaf frame is one no other frame hangs from, attached to a joint that carries no
    further joint: the end of each branch (a finger, a tool). Leaves hanging from an inner
    joint (a sensor frame on a mid link) are left out, as their traces repeat the branch's.
    """
    model = robot.model
    parents = {_parent_frame(f) for f in model.frames}
    inner_joints = set(list(model.parents)[1:])
    return [
        f.name
        for i, f in enumerate(model.frames)
        if i > 0 and i not in parents and int(f.parentJoint) > 0 and int(f.parentJoint) not in inner_joints
    ]


def default_trace_frames(robot: Robot, ee_frame: str) -> list[str]:
    """The frames traced when none are chosen.

    On a chain, ``ee_frame`` alone; on a tree, ``ee_frame`` and every leaf frame, so that
    each branch's motion is seen.
    """
    if not is_tree(robot):
        return [ee_frame]
    return [ee_frame, *(f for f in leaf_frames(robot) if f != ee_frame)]


def _hex(rgb: np.ndarray) -> int:
    r, g, b = (round(255 * float(np.clip(c, 0, 1))) for c in rgb)
    return (r << 16) + (g << 8) + b


def trace_color(i: int, count: int) -> int:
    """Colour of the i-th of ``count`` shown cycles: red for the first, green for the last."""
    s = 0.0 if count <= 1 else i / (count - 1)
    return _hex((1 - s) * _FIRST + s * _LAST)


def camera_offset(points: np.ndarray, *, fov_deg: float = 75.0) -> tuple[np.ndarray, np.ndarray]:
    """Target and camera offset [m] (world frame) that frame ``points``.

    For a planar motion the camera looks along the plane's normal (kept above the
    target), tilted by about 24°; otherwise it takes an oblique view from the front
    right. Its distance makes the points' bounding sphere fill the view.

    Args:
        points: (N, 3) points to frame [m].
        fov_deg: vertical field of view of the camera [deg].
    """
    p = np.asarray(points, float).reshape(-1, 3)
    p = p[np.all(np.isfinite(p), axis=1)]
    if p.shape[0] == 0:
        p = np.zeros((1, 3))
    center = 0.5 * (p.min(axis=0) + p.max(axis=0))
    radius = max(float(np.max(np.linalg.norm(p - center, axis=1))), 0.1)
    direction = np.array([1.0, -1.3, 0.9])  # an oblique view for arms that move in 3-D
    if p.shape[0] >= 3:
        _, s, vt = np.linalg.svd(p - p.mean(axis=0), full_matrices=False)
        if s[0] > 1e-9 and s[-1] < 0.05 * s[0]:  # a planar motion: look along its normal
            normal = vt[-1] if vt[-1][2] >= 0 else -vt[-1]
            tilt = np.array([0.0, -1.0, 0.0]) if abs(normal[2]) > 0.7 else np.array([0.0, 0.0, 1.0])
            direction = normal + 0.45 * tilt
    direction = direction / np.linalg.norm(direction)
    dist = 1.1 * radius / np.sin(np.radians(fov_deg) / 2)  # the bounding sphere fits the view
    return center, dist * direction


def _label_texture(text: str, color: int) -> mg.ImageTexture:
    """A small PNG with ``text`` in a coloured disc, as a meshcat texture."""
    from PIL import Image, ImageDraw, ImageFont

    img = Image.new("RGBA", (64, 64), (0, 0, 0, 0))
    draw = ImageDraw.Draw(img)
    rgb = ((color >> 16) & 255, (color >> 8) & 255, color & 255, 255)
    draw.ellipse((2, 2, 62, 62), fill=rgb)
    try:
        font = ImageFont.load_default(size=40)
    except TypeError:  # Pillow < 10.1
        font = ImageFont.load_default()
    draw.text((32, 33), text, fill=(255, 255, 255, 255), font=font, anchor="mm")
    buf = io.BytesIO()
    img.save(buf, format="PNG")
    return mg.ImageTexture(image=mg.PngImage(buf.getvalue()))


class CycleScene:
    """Arm, joint-point markers, traces and (optionally) a constraint, in one meshcat scene.

    The trace of the first traced frame is the node ``traces/cycle<h>``; each further
    frame's is its child ``traces/cycle<h>/<frame>``, so the one visibility switch of
    ``traces/cycle<h>`` shows or hides all of a cycle's traces.

    Args:
        vis: the meshcat visualizer to draw into.
        robot: the arm (meshes from its URDF, kinematics for the traces).
        clips: the cycles to show (see :func:`~cyclic_arm.viz.clips.cycle_clips`).
        points: (r, n) joint points of the cycle [rad], drawn as markers at ``ee_frame``
            (see :func:`marker_points`).
        ee_frame: end-effector frame of the markers and the force arrow; default the
            model's last frame.
        trace_frames: frames whose paths are traced; default :func:`default_trace_frames`.
        overlay: optional constraint surface and normal force.
        ghosts: also draw a translucent arm at each joint point.

    Attributes:
        visual_fallback: the warning of the stand-in drawn for missing meshes (its ``drawn``
            says which), or None when the arm is drawn with its own visuals.
    """

    def __init__(
        self,
        vis: meshcat.Visualizer,
        robot: Robot,
        clips: Sequence[CycleClip],
        points: np.ndarray,
        *,
        ee_frame: str | None = None,
        trace_frames: Sequence[str] | None = None,
        overlay: ConstraintOverlay | None = None,
        ghosts: bool = False,
    ) -> None:
        from pinocchio.visualize import MeshcatVisualizer

        self.vis = vis
        self.robot = robot
        self.clips = list(clips)
        self.points = np.asarray(points, float)
        self.ee_frame = ee_frame if ee_frame is not None else robot.frame_names[-1]
        robot.frame_id(self.ee_frame)  # raises RobotNotFound listing the frames
        frames = default_trace_frames(robot, self.ee_frame) if trace_frames is None else list(trace_frames)
        if not frames:
            raise ConfigError("give at least one frame to trace", field="viz.frames")
        for f in frames:
            robot.frame_id(f)
        self.trace_frames = list(dict.fromkeys(frames))  # each frame once, in the order given
        self.overlay = overlay
        geom, self.visual_fallback = arm_geometry(robot)
        for obj in geom.geometryObjects:  # Pinocchio names each node after its geometry object
            obj.name = scene_key(obj.name)
        self.arm = MeshcatVisualizer(robot.model, None, geom)
        self.arm.initViewer(viewer=vis)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", UserWarning)
            self.arm.loadViewerModel(rootNodeName=f"{ROOT}/arm")
        self.point_xyz = np.array([self.ee(q) for q in self.points]).reshape(-1, 3)
        #: frame -> one (S, 3) trace [m] per clip
        self.frame_traces = {
            f: [np.array([robot.frame_position(np.asarray(q, float), f) for q in c.samples]) for c in self.clips]
            for f in self.trace_frames
        }
        self.traces = self.frame_traces[self.trace_frames[0]]
        self._frame_camera()
        self._draw_points()
        self._draw_traces()
        if ghosts:
            self._draw_ghosts(geom)
        if overlay is not None:
            self._draw_overlay()

    # ------------------------------------------------------------------ pieces
    def ee(self, q: np.ndarray) -> np.ndarray:
        """End-effector position at q [m]."""
        return self.robot.frame_position(np.asarray(q, float), self.ee_frame)

    @property
    def extent(self) -> float:
        """Size of the scene: largest distance of a trace point from the base [m]."""
        pts = np.vstack([self.point_xyz, *(t for ts in self.frame_traces.values() for t in ts)])
        return max(float(np.max(np.linalg.norm(pts, axis=1))), 0.1)

    def _draw_points(self) -> None:
        s = 0.025 * self.extent
        for k, xyz in enumerate(self.point_xyz):
            color = POINT_COLORS[k % len(POINT_COLORS)]
            node = self.vis[f"{ROOT}/points/p{k + 1}"]
            node["marker"].set_object(mg.Sphere(s), mg.MeshLambertMaterial(color=color, opacity=0.8))
            node["marker"].set_transform(mtf.translation_matrix(xyz))
            label = mg.MeshBasicMaterial(map=_label_texture(str(k + 1), color), transparent=True)
            node["label"].set_object(mg.Box([3 * s, 3 * s, 1e-4]), label)
            node["label"].set_transform(self._facing_camera(xyz + np.array([0.0, 0.0, 3.0 * s])))

    def _facing_camera(self, origin: np.ndarray) -> np.ndarray:
        """Pose at ``origin`` whose z axis points at the camera, x to the screen's right."""
        z = self.camera_position - self.camera_target
        z = z / np.linalg.norm(z)
        x = np.cross([0.0, 0.0, 1.0], z)
        x = x / np.linalg.norm(x) if np.linalg.norm(x) > 1e-6 else np.array([1.0, 0.0, 0.0])
        m = np.eye(4)
        m[:3, 0], m[:3, 1], m[:3, 2], m[:3, 3] = x, np.cross(z, x), z, origin
        return m

    def trace_path(self, cycle: int, frame: str) -> str:
        """The scene path (below the visualizer's root) of ``frame``'s trace in cycle ``cycle``."""
        base = f"{ROOT}/traces/cycle{cycle}"
        return base if frame == self.trace_frames[0] else f"{base}/{scene_key(frame)}"

    def _draw_traces(self) -> None:
        for frame, traces in self.frame_traces.items():
            for i, (clip, xyz) in enumerate(zip(self.clips, traces, strict=True)):
                self._draw_trace(self.vis[self.trace_path(clip.cycle, frame)], xyz, trace_color(i, len(self.clips)))

    def _draw_trace(self, node: meshcat.Visualizer, xyz: np.ndarray, color: int) -> None:
        geom = mg.PointsGeometry(np.ascontiguousarray(xyz.T, dtype=np.float32))
        node.set_object(mg.Line(geom, mg.LineBasicMaterial(color=color, linewidth=2.0)))
        # WebGL draws lines one pixel wide: dots along the trace keep it visible
        rgb = np.array([(color >> 16) & 255, (color >> 8) & 255, color & 255], np.float32) / 255.0
        dots = mg.PointsGeometry(geom.position, color=np.ascontiguousarray(np.tile(rgb, (xyz.shape[0], 1)).T))
        node["dots"].set_object(mg.Points(dots, mg.PointsMaterial(size=0.012 * self.extent)))

    def _draw_ghosts(self, geom: pin.GeometryModel) -> None:
        from pinocchio.visualize import MeshcatVisualizer

        for k, q in enumerate(self.points):
            ghost = MeshcatVisualizer(self.robot.model, None, geom)
            ghost.initViewer(viewer=self.vis)
            c = POINT_COLORS[k % len(POINT_COLORS)]
            rgba = [((c >> 16) & 255) / 255, ((c >> 8) & 255) / 255, (c & 255) / 255, 0.25]
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", UserWarning)
                ghost.loadViewerModel(rootNodeName=f"{ROOT}/ghosts/p{k + 1}", visual_color=rgba)
            ghost.display(q)

    def _draw_overlay(self) -> None:
        ov = self.overlay
        node = self.vis[f"{ROOT}/constraint/surface"]
        if ov.kind == "sphere":
            shape = mg.Sphere(float(ov.radius))
        elif ov.kind == "line":
            shape = mg.Cylinder(ov.size, 0.004 * self.extent)
        else:
            shape = mg.Box([ov.size, ov.size, 0.002 * ov.size])
        node.set_object(shape, mg.MeshLambertMaterial(color=ov.color, opacity=0.35))
        node.set_transform(ov.surface_pose())
        if ov.force is not None:
            self.vis[f"{ROOT}/constraint/force"].set_object(
                mg.Cylinder(1.0, 0.008 * self.extent), mg.MeshLambertMaterial(color=0xCC2222)
            )

    def _frame_camera(self) -> None:
        # meshcat 0.3.2's orbit controls always aim at the world origin, so the scene is
        # shifted to put the framed points' centre there (grid lowered to the base, the
        # world axes hidden since they no longer mark the base).
        base = np.zeros((1, 3))
        traced = (t for ts in self.frame_traces.values() for t in ts)
        target, offset = camera_offset(np.vstack([base, self.point_xyz, *traced]))
        self.camera_target, self.camera_position = target, target + offset
        self.vis[ROOT].set_transform(mtf.translation_matrix(-target))
        self.vis["/Grid"].set_transform(mtf.translation_matrix([0.0, 0.0, -float(target[2])]))
        self.vis["/Axes"].set_property("visible", False)
        # the camera's own frame is y-up: world (x, y, z) is (x, z, -y) there
        self.vis["/Cameras/default/rotated/<object>"].set_property(
            "position", [float(offset[0]), float(offset[2]), float(-offset[1])]
        )

    # ------------------------------------------------------------------ motion
    def force_pose(self, q: np.ndarray, force) -> tuple[np.ndarray, float]:
        """Pose of the force arrow and its length [m], for the normal force χ [N] at q [rad].

        The arrow starts at the end effector and points along the reaction G(p)'χ (for a
        plane, ±normal); its y axis (meshcat's cylinder axis) carries the direction and
        its length is ``force_scale·|G(p)'χ|``, kept above 1 µm so the scale stays invertible.
        """
        ov = self.overlay
        p = self.ee(q)
        vec = ov.force_vector(p, force)
        mag = float(np.linalg.norm(vec))
        axis = vec / mag if mag > 1e-12 else ov.normals(p)[0]
        length = max(ov.force_scale * mag, 1e-6)
        return frame_with_axis(axis, 1, p + 0.5 * length * axis), length

    def show(self, q: np.ndarray, *, force: float | None = None, frame=None) -> None:
        """Place the arm (and the force arrow) at q, live or into an animation frame.

        Args:
            q: joint positions [rad].
            force: normal force χ [N] for the arrow (m values on a line), if the overlay has one.
            frame: an animation frame (``Animation.at_frame(vis, i)``); None draws live.
        """
        viewer = self.arm.viewer
        if frame is not None:
            self.arm.viewer = frame
        try:
            self.arm.display(np.asarray(q, float))
        finally:
            self.arm.viewer = viewer
        if force is None or self.overlay is None or self.overlay.force is None:
            return
        pose, length = self.force_pose(q, force)
        if frame is None:
            self.vis[f"{ROOT}/constraint/force"].set_transform(pose @ np.diag([1.0, length, 1.0, 1.0]))
        else:
            node = frame[f"{ROOT}/constraint/force"]
            node.set_transform(pose)
            node.set_property("scale", "vector3", [1.0, length, 1.0])
