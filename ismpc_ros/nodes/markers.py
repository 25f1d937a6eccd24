"""visualization_msgs/MarkerArray of the walk (what `walk_visualizer` publishes on walk/markers).

Pure functions from the planner's latest messages to markers, tested without spinning. One
array per publication, starting with a DELETEALL marker (so nothing stale stays in RViz or
Foxglove, live or from a bag), then, in the namespaces:

- `footsteps`: every step of walk/footsteps as a thin box of the sole's size (left blue, right
  red); the current support (the first step, two in double stance) opaque, planned ones
  translucent;
- `footstep_numbers`: each step's number, counted from the first support of the run;
- `support_polygon`: the convex hull of the support soles, a closed line on the ground;
- `zmp_prediction`, `com_prediction`: the planned paths (walk/*_prediction);
- `zmp_ref`, `com_ref`: spheres at the current references;
- `push`: an arrow into the CoM along a push's force (odom frame) while it acts.

A marker with a non-finite number anywhere (pose, scale, points) is dropped, never published:
RViz rejects such a marker with an error and Foxglove draws garbage.
"""

from dataclasses import dataclass
import math
from typing import NamedTuple

import numpy as np

from ismpc_core.geometry import convex_hull, rectangle_corners
from ismpc_ros.wire import fast_cdr, msgs
from ismpc_ros.wire.conversions import header, quaternion_to_yaw, time_from_msg, time_parts
from ismpc_ros.wire.sole import FOOT_LENGTH, FOOT_WIDTH

ARROW, CUBE, SPHERE, LINE_STRIP, TEXT_VIEW_FACING = 0, 1, 2, 4, 9  # visualization_msgs/Marker
ADD, DELETEALL = 0, 3
SIDE_COLOURS = {0: (0.12, 0.47, 0.71), 1: (0.84, 0.15, 0.16)}  # left, right (r, g, b)
SOLE_THICKNESS = 0.004  # [m] of the footstep boxes
DOUBLE_STANCE = 2       # ismpc/FootstepPlan.DOUBLE_STANCE


@dataclass(frozen=True)
class MarkerStyle:
    """Sizes of the markers.

    Attributes:
        sole_length: [m] footstep box, along the foot.
        sole_width: [m] footstep box, across the foot.
        line_width: [m] paths and the support polygon.
        sphere_diameter: [m] the CoM and ZMP references.
        push_scale: [m/N] arrow length per newton of push force.
    """

    sole_length: float = FOOT_LENGTH
    sole_width: float = FOOT_WIDTH
    line_width: float = 0.006
    sphere_diameter: float = 0.025
    push_scale: float = 0.01


@dataclass
class WalkView:
    """The latest messages the markers are drawn from (None: not received yet)."""

    footsteps: object = None        # ismpc/FootstepPlan
    com_prediction: object = None   # nav_msgs/Path
    zmp_prediction: object = None   # nav_msgs/Path
    com_ref: object = None          # ismpc/CoMState
    zmp_ref: object = None          # geometry_msgs/PointStamped
    com_state: object = None        # ismpc/CoMState (where a push arrow points)
    pushes: tuple = ()              # ismpc/Push messages that may still act
    first_step_number: int = 0      # number of the plan's first step


class _Spec(NamedTuple):
    """One marker's own values as plain floats (every other field is the Marker default):
    what both the message objects and the CDR bytes are made from."""

    ns: str
    id: int
    kind: int
    rgba: tuple                        # (r, g, b, a)
    scale: tuple                       # (x, y, z)
    position: tuple = (0.0, 0.0, 0.0)
    orientation: tuple = (0.0, 0.0, 0.0, 1.0)
    points: tuple = ()                 # ((x, y, z), ...)
    text: str = ''


def _spec(ns: str, marker_id: int, kind: int, rgb, alpha: float, scale, position=None,
          orientation=None, points=(), text: str = '') -> _Spec:
    r, g, b = rgb
    sx, sy, sz = scale
    return _Spec(str(ns), int(marker_id), int(kind), (float(r), float(g), float(b), float(alpha)),
                 (float(sx), float(sy), float(sz)),
                 (0.0, 0.0, 0.0) if position is None else tuple(map(float, position)),
                 (0.0, 0.0, 0.0, 1.0) if orientation is None else tuple(map(float, orientation)),
                 tuple(points), str(text))


def _finite_spec(spec: _Spec) -> bool:
    """Whether every number of the pose, scale and points is finite (`is_finite_marker`)."""
    isfinite = math.isfinite
    return all(map(isfinite, spec.position + spec.orientation + spec.scale)) and \
        all(isfinite(v) for point in spec.points for v in point)


class _MarkerFactory:
    """Builds the markers of one array with `msgs.constructor` (positional, in .msg order).

    A default-constructed Marker builds its dozen nested messages (an image and a mesh among
    them) and every field set after it goes through the checked setters. Here the fields
    nobody draws from (lifetime, texture, mesh file) are one default object shared by the
    array's markers (the same bytes), so edit a marker's own fields, never those.
    """

    def __init__(self, header):
        self.header = header
        self._new = msgs.constructor('visualization_msgs/msg/Marker')
        self._new_pose = msgs.constructor('geometry_msgs/msg/Pose')
        self._new_point = msgs.constructor('geometry_msgs/msg/Point')
        self._new_vector = msgs.constructor('geometry_msgs/msg/Vector3')
        self._new_quaternion = msgs.constructor('geometry_msgs/msg/Quaternion')
        self._new_colour = msgs.constructor('std_msgs/msg/ColorRGBA')
        self._lifetime = msgs.get('builtin_interfaces/msg/Duration')()
        self._texture = msgs.get('sensor_msgs/msg/CompressedImage')()
        self._mesh_file = msgs.get('visualization_msgs/msg/MeshFile')()

    def marker(self, spec: _Spec):
        """The Marker of `spec`, in `header`."""
        new_point = self._new_point
        pose = self._new_pose(new_point(*spec.position), self._new_quaternion(*spec.orientation))
        return self._new(self.header, spec.ns, spec.id, spec.kind, ADD, pose,
                         self._new_vector(*spec.scale), self._new_colour(*spec.rgba),
                         self._lifetime, False, [new_point(*p) for p in spec.points], [], '',
                         self._texture, [], spec.text, '', self._mesh_file, False)


def is_finite_marker(marker) -> bool:
    """Whether every number of a marker's pose, scale and points is finite."""
    p, q, s = marker.pose.position, marker.pose.orientation, marker.scale
    values = [p.x, p.y, p.z, q.x, q.y, q.z, q.w, s.x, s.y, s.z]
    for point in marker.points:
        values += (point.x, point.y, point.z)
    return all(map(math.isfinite, values))


def _footstep_markers(plan, style: MarkerStyle, first_number: int) -> list[_Spec]:
    result = []
    support = 2 if plan.phase == DOUBLE_STANCE else 1
    for i, step in enumerate(plan.steps):
        rgb = SIDE_COLOURS.get(int(step.side), (0.5, 0.5, 0.5))
        position, q = step.pose.position, step.pose.orientation
        result.append(_spec(
            'footsteps', i, CUBE, rgb, 0.9 if i < support else 0.35,
            (style.sole_length, style.sole_width, SOLE_THICKNESS),
            position=(position.x, position.y, SOLE_THICKNESS / 2),
            orientation=(q.x, q.y, q.z, q.w)))
        result.append(_spec(
            'footstep_numbers', i, TEXT_VIEW_FACING, (1.0, 1.0, 1.0), 1.0, (0.0, 0.0, 0.04),
            position=(position.x, position.y, 0.03), text=str(first_number + i)))
    feet = [step for step in plan.steps[:support]
            if math.isfinite(step.pose.position.x) and math.isfinite(step.pose.position.y)]
    if feet:
        corners = np.vstack([rectangle_corners(
            (s.pose.position.x, s.pose.position.y), quaternion_to_yaw(s.pose.orientation),
            (style.sole_length / 2, style.sole_width / 2)) for s in feet])
        hull = convex_hull(corners)
        result.append(_spec(
            'support_polygon', 0, LINE_STRIP, (0.2, 0.8, 0.2), 1.0, (style.line_width, 0.0, 0.0),
            points=[(x, y, 0.002) for x, y in np.vstack([hull, hull[:1]]).tolist()]))
    return result


def _path_marker(ns: str, path, rgb, style: MarkerStyle) -> _Spec:
    return _spec(ns, 0, LINE_STRIP, rgb, 1.0, (style.line_width, 0.0, 0.0),
                 points=[(float(p.pose.position.x), float(p.pose.position.y),
                          float(p.pose.position.z)) for p in path.poses])


def _sphere(ns: str, position, rgb, style: MarkerStyle) -> _Spec:
    d = style.sphere_diameter
    return _spec(ns, 0, SPHERE, rgb, 1.0, (d, d, d),
                 position=(position.x, position.y, position.z))


def push_active(push, now: float, minimum_display: float = 0.0) -> bool:
    """Whether a push (ismpc/Push) acts at `now` [s]: from its stamp for its duration (at
    least `minimum_display` [s], so that a short push is seen at 10-20 Hz)."""
    start = time_from_msg(push.header.stamp)
    return start - 1e-9 <= now < start + max(float(push.duration), minimum_display)


def _specs(view: WalkView, now: float, style: MarkerStyle, minimum_push_display: float
           ) -> list[_Spec]:
    """Every marker of the walk at `now`, finite or not, in the array's order."""
    specs = []
    if view.footsteps is not None:
        specs += _footstep_markers(view.footsteps, style, view.first_step_number)
    if view.zmp_prediction is not None:
        specs.append(_path_marker('zmp_prediction', view.zmp_prediction, (0.17, 0.63, 0.17),
                                  style))
    if view.com_prediction is not None:
        specs.append(_path_marker('com_prediction', view.com_prediction, (0.1, 0.1, 0.1),
                                  style))
    if view.zmp_ref is not None:
        specs.append(_sphere('zmp_ref', view.zmp_ref.point, (0.17, 0.63, 0.17), style))
    if view.com_ref is not None:
        specs.append(_sphere('com_ref', view.com_ref.position, (0.1, 0.1, 0.1), style))
    if view.com_state is not None:
        target = view.com_state.position
        for i, push in enumerate(p for p in view.pushes
                                 if push_active(p, now, minimum_push_display)):
            force = np.array([push.force.x, push.force.y, push.force.z]) * style.push_scale
            specs.append(_spec(
                'push', i, ARROW, (0.8, 0.0, 0.8), 1.0, (0.012, 0.025, 0.03),
                points=[(float(target.x - force[0]), float(target.y - force[1]),
                         float(target.z - force[2])),
                        (float(target.x), float(target.y), float(target.z))]))
    return specs


def walk_markers(view: WalkView, now: float, frame_id: str, style: MarkerStyle = MarkerStyle(),
                 minimum_push_display: float = 0.0):
    """The MarkerArray of the walk at `now` [s]; returns (array, dropped non-finite markers).

    Args:
        view: the latest messages.
        now: [s] node clock (the markers' stamp, and which pushes act).
        frame_id: frame of every marker (the planner's, normally odom).
        style: sizes.
        minimum_push_display: [s] see `push_active`.
    """
    new = _MarkerFactory(header(now, frame_id))
    clear = msgs.get('visualization_msgs/msg/Marker')()
    clear.header = new.header
    clear.action = DELETEALL
    specs = _specs(view, now, style, minimum_push_display)
    kept = [new.marker(spec) for spec in specs if _finite_spec(spec)]
    array = msgs.constructor('visualization_msgs/msg/MarkerArray')([clear] + kept)
    return array, len(specs) - len(kept)


# The CDR of a MarkerArray, packed from the specs (`fast_cdr.Codecs.packer`): building the
# markers as message objects and serialising them cost about 0.3 ms a publication. A marker's
# leaves in .msg order: header, ns, id, type, action, pose, scale, colour, lifetime,
# frame_locked, points, colors, texture_resource, texture (header, format, data),
# uv_coordinates, text, mesh_resource, mesh_file (filename, data), mesh_use_embedded_materials.
_CLEAR: dict[str, tuple] = {}  # message backend -> `_clear_leaves`


def _clear_leaves() -> tuple:
    """The pose, scale and colour leaves of a default Marker (the DELETEALL one) of the
    message backend in use (rosbags' classes default every number to 0, rosidl's the
    quaternion's w to 1), kept per backend."""
    backend = msgs.backend()
    leaves = _CLEAR.get(backend)
    if leaves is None:
        m = msgs.get('visualization_msgs/msg/Marker')()
        p, q, s = m.pose.position, m.pose.orientation, m.scale
        leaves = _CLEAR[backend] = (p.x, p.y, p.z, q.x, q.y, q.z, q.w, s.x, s.y, s.z,
                                    m.color.r, m.color.g, m.color.b, m.color.a)
    return leaves


def walk_markers_cdr(view: WalkView, now: float, frame_id: str,
                     style: MarkerStyle = MarkerStyle(), minimum_push_display: float = 0.0
                     ) -> tuple[bytes, int]:
    """The CDR of `walk_markers(...)`'s array, and the dropped markers' count (the same)."""
    sec, nanosec = time_parts(now)
    frame = str(frame_id).encode()
    length = len(frame)
    specs = _specs(view, now, style, minimum_push_display)
    kept = [spec for spec in specs if _finite_spec(spec)]
    leaves = (sec, nanosec, length + 1, frame)  # each marker's header
    # lengths: per marker its frame, ns, points, colors, texture_resource, texture's frame,
    # format and data, uv_coordinates, text, mesh_resource, mesh_file's filename and data
    lengths = [len(kept) + 1, length, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0]
    values = [fast_cdr.CDR_LE_HEADER, len(kept) + 1, *leaves, 1, b'', 0, 0, DELETEALL,
              *_clear_leaves(), 0, 0, False, 0, 0, 1, b'', *_DEFAULT_TEXTURE, 0, 1,
              b'', 1, b'', *_DEFAULT_MESH, False]
    for spec in kept:
        ns, text = spec.ns.encode(), spec.text.encode()
        lengths += (length, len(ns), len(spec.points), 0, 0, 0, 0, 0, 0, len(text), 0, 0, 0)
        values += (*leaves, len(ns) + 1, ns, spec.id, spec.kind, ADD, *spec.position,
                   *spec.orientation, *spec.scale, *spec.rgba, 0, 0, False, len(spec.points))
        for point in spec.points:
            values += point
        values += (0, 1, b'', *_DEFAULT_TEXTURE, 0, len(text) + 1, text, 1, b'',
                   *_DEFAULT_MESH, False)
    packer = msgs.packer('visualization_msgs/msg/MarkerArray', tuple(lengths))
    return packer.pack(*values), len(specs) - len(kept)


# a default CompressedImage (header at 0 in frame '', format '', no data) and MeshFile
_DEFAULT_TEXTURE = (0, 0, 1, b'', 1, b'', 0, b'')
_DEFAULT_MESH = (1, b'', 0, b'')
