"""The vehicle's static transforms (config/vehicle.yaml), as plain tuples and as tf messages."""
import math

import numpy as np


class VehicleError(ValueError):
    """A malformed vehicle.yaml; the message names the entry and the field."""


def quaternion_from_rpy(roll, pitch, yaw):
    """(x, y, z, w) of the fixed-axis rotation roll about x, then pitch about y, then yaw about z
    (radians), the convention of tf2::Quaternion::setRPY."""
    cr, sr = math.cos(roll / 2), math.sin(roll / 2)
    cp, sp = math.cos(pitch / 2), math.sin(pitch / 2)
    cy, sy = math.cos(yaw / 2), math.sin(yaw / 2)
    return (sr * cp * cy - cr * sp * sy, cr * sp * cy + sr * cp * sy,
            cr * cp * sy - sr * sp * cy, cr * cp * cy + sr * sp * sy)


def _vector(entry, key, where):
    value = entry.get(key)
    if not isinstance(value, (list, tuple)) or len(value) != 3 or \
            not all(isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) for v in value):
        raise VehicleError('%s: %s must be a list of 3 finite numbers, not %r' % (where, key, value))
    return [float(v) for v in value]


def parse_transforms(config, source='vehicle.yaml'):
    """[(parent, child, (x, y, z), (qx, qy, qz, qw))] from the parsed YAML {transforms: [...]}."""
    entries = (config or {}).get('transforms') if isinstance(config, dict) else None
    if not isinstance(entries, list) or not entries:
        raise VehicleError('%s: expected a non-empty list under "transforms"' % source)
    out, children = [], set()
    for k, entry in enumerate(entries):
        where = '%s: transforms[%d]' % (source, k)
        if not isinstance(entry, dict):
            raise VehicleError('%s: must be a mapping with parent, child, xyz, rpy_deg' % where)
        parent, child = entry.get('parent'), entry.get('child')
        for key, name in (('parent', parent), ('child', child)):
            if not isinstance(name, str) or not name or name.startswith('/'):
                raise VehicleError('%s: %s must be a frame name without a leading "/", not %r' % (where, key, name))
        if child in children:
            raise VehicleError('%s: frame %s is the child of two transforms' % (where, child))
        children.add(child)
        xyz = _vector(entry, 'xyz', where)
        rpy = np.radians(_vector(entry, 'rpy_deg', where))
        out.append((parent, child, tuple(xyz), quaternion_from_rpy(*rpy)))
    return out


def transform_msgs(transforms, stamp):
    """geometry_msgs/TransformStamped messages of parse_transforms' tuples."""
    from geometry_msgs.msg import TransformStamped
    msgs = []
    for parent, child, xyz, q in transforms:
        m = TransformStamped()
        m.header.stamp, m.header.frame_id, m.child_frame_id = stamp, parent, child
        t, r = m.transform.translation, m.transform.rotation
        t.x, t.y, t.z = xyz
        r.x, r.y, r.z, r.w = q
        msgs.append(m)
    return msgs
