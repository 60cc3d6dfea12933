"""3D view of a run: visualization_msgs/MarkerArray data of the vehicles and the cable (ROS-free core).

Frame
-----
Markers are expressed in a local tangent plane, **ENU** (x east, y north, z up), with its origin at a
fixed reference point (by convention the first vehicle's position at t_0) and its axes from that point's
*geodetic* latitude/longitude (WGS84 normal): ``r_enu = C_enu_ecef (r_ecef - r_ref_ecef)`` with
``C_enu_ecef`` the rows (east, north, up) of :func:`iac_core.earth.dcm_ned_from_ecef` reordered/negated.
``frame_id`` is :data:`FRAME_ID` (``"iac_ltp_enu"``); a viewer (RViz fixed frame, Foxglove display frame)
is set to that name. ENU rather than NED because RViz/Foxglove render z up.

Over the few tens of kilometres of a capture maneuver the plane is a faithful picture (the Earth's curvature
drops 8 km away by ~5 m); it is a view, not a computation frame.

Use
---
::

    ltp = LocalTangentPlane.at(r_ref_ecef_m)                 # once per run
    specs = build_markers(ltp, vehicles, cable_points_ecef_m)  # each (n-th) step; ROS-free
    msg = to_marker_array(specs, stamp_ns)                     # rclpy visualization_msgs/MarkerArray
    msg = to_marker_array_rosbags(specs, stamp_ns, typestore)  # the same as a rosbags message (offline bags)
    data = marker_array_cdr(specs, stamp_ns)                   # its canonical CDR bytes (the recorder)

or directly from state messages (rclpy or rosbags objects with iac_interfaces' VehicleState / CableState
fields): ``markers_from_messages(ltp, [lv_state, ac_state, cd_state], cable_state)``.
"""
from dataclasses import dataclass, field

import numpy as np

from iac_core.earth import LocalTangentPlane
from iac_core.errors import StateError

from iac_analysis.bagio import default_message

__all__ = ['FRAME_ID', 'MARKER_TOPIC', 'LocalTangentPlane', 'MarkerSpec', 'VehicleMarkerInput', 'build_markers',
           'markers_from_messages', 'to_marker_array', 'to_marker_array_rosbags', 'marker_array_fields',
           'marker_array_cdr', 'SPHERE', 'ARROW',
           'LINE_STRIP', 'TEXT_VIEW_FACING', 'VEHICLE_STYLE']

FRAME_ID = 'iac_ltp_enu'
MARKER_TOPIC = '/viz/markers'
# visualization_msgs/Marker type constants (values fixed by the message definition)
ARROW, SPHERE, LINE_STRIP, TEXT_VIEW_FACING = 0, 2, 4, 9
ADD = 0

# Per vehicle type: sphere diameter [m] (exaggerated so that the vehicles show at the formation's km scale)
# and RGBA colour.
VEHICLE_STYLE = {
    'lv': (40.0, (0.85, 0.2, 0.15, 1.0)),
    'ac': (40.0, (0.15, 0.35, 0.9, 1.0)),
    'cd': (12.0, (0.95, 0.7, 0.1, 1.0)),
    'prescribed': (12.0, (0.6, 0.6, 0.6, 1.0)),
}
CABLE_COLOR = (0.1, 0.1, 0.1, 1.0)
CABLE_WIDTH_M = 2.0           # LINE_STRIP scale.x: line width
ARROW_TIME_S = 2.0            # velocity arrows show the displacement over this time
ARROW_SHAFT_M, ARROW_HEAD_M = 4.0, 10.0


@dataclass
class VehicleMarkerInput:
    name: str
    vehicle_type: str
    r_ecef_m: np.ndarray
    v_ecef_mps: np.ndarray


@dataclass
class MarkerSpec:
    """ROS-free description of one visualization_msgs/Marker (positions in the ENU plane, metres)."""
    ns: str
    id: int
    type: int
    position: tuple = (0.0, 0.0, 0.0)
    orientation_xyzw: tuple = (0.0, 0.0, 0.0, 1.0)
    scale: tuple = (1.0, 1.0, 1.0)
    color_rgba: tuple = (1.0, 1.0, 1.0, 1.0)
    points: np.ndarray = None          # (N, 3) for ARROW (2 points) and LINE_STRIP
    text: str = ''
    extra: dict = field(default_factory=dict)


def build_markers(ltp, vehicles, cable_points_ecef_m=None, arrow_time_s=ARROW_TIME_S, labels=True):
    """Marker specs: per vehicle a sphere, a velocity arrow (displacement over ``arrow_time_s``) and a name
    label; the cable as a LINE_STRIP through its points (attachment first). Namespaces 'vehicles',
    'velocity', 'labels', 'cable'; ids are the vehicle's index (stable across steps, so each step's array
    replaces the previous one in the viewer)."""
    specs = []
    for i, v in enumerate(vehicles):
        r = ltp.position(v.r_ecef_m)
        vel = ltp.vector(v.v_ecef_mps)
        if not (np.all(np.isfinite(r)) and np.all(np.isfinite(vel))):
            raise StateError(f'{v.name}: non-finite position or velocity for the marker: r={r}, v={vel}')
        d, rgba = VEHICLE_STYLE.get(v.vehicle_type, VEHICLE_STYLE['prescribed'])
        p = tuple(float(c) for c in r)
        specs.append(MarkerSpec('vehicles', i, SPHERE, p, scale=(d, d, d), color_rgba=rgba))
        specs.append(MarkerSpec('velocity', i, ARROW, scale=(ARROW_SHAFT_M, ARROW_HEAD_M, ARROW_HEAD_M),
                                color_rgba=rgba, points=np.stack([r, r + arrow_time_s * vel])))
        if labels:
            specs.append(MarkerSpec('labels', i, TEXT_VIEW_FACING, (p[0], p[1], p[2] + 1.5 * d),
                                    scale=(1.0, 1.0, 2.0 * d), color_rgba=rgba, text=v.name))
    if cable_points_ecef_m is not None:
        P = np.asarray(cable_points_ecef_m, dtype=float).reshape(-1, 3)
        if P.shape[0] >= 2:
            specs.append(MarkerSpec('cable', 0, LINE_STRIP, scale=(CABLE_WIDTH_M, 0.0, 0.0),
                                    color_rgba=CABLE_COLOR, points=ltp.position(P)))
    return specs


def _xyz(o):
    return np.array([o.x, o.y, o.z], dtype=float)


def markers_from_messages(ltp, states, cable_state=None, **kw):
    """:func:`build_markers` from VehicleState messages (rclpy or rosbags objects; fields position_ecef,
    velocity_ecef, name, vehicle_type) and an optional CableState (points_ecef, 3N values)."""
    veh = [VehicleMarkerInput(s.name, s.vehicle_type, _xyz(s.position_ecef), _xyz(s.velocity_ecef)) for s in states]
    pts = None if cable_state is None else np.asarray(cable_state.points_ecef, dtype=float)
    return build_markers(ltp, veh, pts, **kw)


def _stamp(stamp_ns):
    stamp_ns = int(stamp_ns)
    return stamp_ns // 1_000_000_000, stamp_ns % 1_000_000_000


def _fill_markers(specs, stamp_ns, frame_id, new_marker, point_cls):
    """Marker objects of the specs, built by ``new_marker()`` with points of ``point_cls`` (rclpy or rosbags)."""
    sec, nsec = _stamp(stamp_ns)
    markers = []
    for s in specs:
        m = new_marker()
        m.header.stamp.sec, m.header.stamp.nanosec = sec, nsec
        m.header.frame_id = frame_id
        m.ns, m.id, m.type, m.action = s.ns, int(s.id), int(s.type), ADD
        m.pose.position.x, m.pose.position.y, m.pose.position.z = (float(c) for c in s.position)
        (m.pose.orientation.x, m.pose.orientation.y, m.pose.orientation.z,
         m.pose.orientation.w) = (float(c) for c in s.orientation_xyzw)
        m.scale.x, m.scale.y, m.scale.z = (float(c) for c in s.scale)
        m.color.r, m.color.g, m.color.b, m.color.a = (float(c) for c in s.color_rgba)
        if s.points is not None:
            m.points = [point_cls(x=float(p[0]), y=float(p[1]), z=float(p[2])) for p in s.points]
        m.text = s.text
        markers.append(m)
    return markers


def _xyz_fields(p):
    return {'x': float(p[0]), 'y': float(p[1]), 'z': float(p[2])}


def marker_array_fields(specs, stamp_ns, frame_id=FRAME_ID):
    """The MarkerArray of the specs as a field dict (``iac_runtime.wire`` style: nested dicts, unset fields keep
    their default): the same message as :func:`to_marker_array`."""
    sec, nsec = _stamp(stamp_ns)
    markers = []
    for s in specs:
        o = [float(c) for c in s.orientation_xyzw]
        sc = [float(c) for c in s.scale]
        c = [float(v) for v in s.color_rgba]
        m = {'header': {'stamp': {'sec': sec, 'nanosec': nsec}, 'frame_id': frame_id},
             'ns': s.ns, 'id': int(s.id), 'type': int(s.type), 'action': ADD,
             'pose': {'position': _xyz_fields(s.position), 'orientation': {'x': o[0], 'y': o[1], 'z': o[2], 'w': o[3]}},
             'scale': {'x': sc[0], 'y': sc[1], 'z': sc[2]}, 'color': {'r': c[0], 'g': c[1], 'b': c[2], 'a': c[3]},
             'text': s.text}
        if s.points is not None:
            m['points'] = [_xyz_fields(p) for p in np.asarray(s.points, dtype=float).tolist()]
        markers.append(m)
    return {'markers': markers}


def marker_array_cdr(specs, stamp_ns, frame_id=FRAME_ID):
    """Canonical CDR bytes of :func:`to_marker_array`'s message (``iac_runtime.cdr.fields_encoder``: no rclpy message
    built; what the recorder writes on ``/viz/markers``)."""
    from visualization_msgs.msg import MarkerArray

    from .cdr import fields_encoder
    return fields_encoder(MarkerArray)(marker_array_fields(specs, stamp_ns, frame_id))


def to_marker_array(specs, stamp_ns, frame_id=FRAME_ID):
    """An rclpy visualization_msgs/MarkerArray of the specs, header stamp = sim time ``stamp_ns``."""
    from geometry_msgs.msg import Point
    from visualization_msgs.msg import Marker, MarkerArray
    return MarkerArray(markers=_fill_markers(specs, stamp_ns, frame_id, Marker, Point))


def to_marker_array_rosbags(specs, stamp_ns, typestore, frame_id=FRAME_ID):
    """The same MarkerArray as a rosbags message object (for bags written without rclpy, e.g. monolithic
    mode): serialize with ``typestore.serialize_cdr(msg, 'visualization_msgs/msg/MarkerArray')``."""
    markers = _fill_markers(specs, stamp_ns, frame_id,
                            lambda: default_message(typestore, 'visualization_msgs/msg/Marker'),
                            typestore.types['geometry_msgs/msg/Point'])
    return typestore.types['visualization_msgs/msg/MarkerArray'](markers=markers)
