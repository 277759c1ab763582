"""TUM trajectory files: "t x y z qx qy qz qw" per line.

Lines starting with '#' and blank lines are skipped, as evo and the TUM RGB-D tools do.
Stamps must increase strictly (a repeated or backwards stamp is almost always a bag
played twice or a clock mix-up, and association would silently pick one of them).
"""
import math
import os
import tempfile
from dataclasses import dataclass

import numpy as np


class TumError(ValueError):
    """A TUM file cannot be read; the message names the file and, where known, the line."""


def quaternion_to_matrix(q):
    """Rotation matrices (N x 3 x 3) from unit quaternions (N x 4, order qx qy qz qw).

    Written out here instead of pulling in scipy for one formula (Hamilton convention,
    the one ROS and TUM use).
    """
    q = np.asarray(q, dtype=float).reshape(-1, 4)
    x, y, z, w = q[:, 0], q[:, 1], q[:, 2], q[:, 3]
    r = np.empty((len(q), 3, 3))
    r[:, 0, 0] = 1 - 2 * (y * y + z * z)
    r[:, 0, 1] = 2 * (x * y - z * w)
    r[:, 0, 2] = 2 * (x * z + y * w)
    r[:, 1, 0] = 2 * (x * y + z * w)
    r[:, 1, 1] = 1 - 2 * (x * x + z * z)
    r[:, 1, 2] = 2 * (y * z - x * w)
    r[:, 2, 0] = 2 * (x * z - y * w)
    r[:, 2, 1] = 2 * (y * z + x * w)
    r[:, 2, 2] = 1 - 2 * (x * x + y * y)
    return r


def matrix_to_quaternion(r):
    """Unit quaternions (N x 4, qx qy qz qw, qw >= 0) from rotation matrices (N x 3 x 3).

    Uses the largest-diagonal branch of Shepperd's method per matrix, which stays
    accurate for every rotation.
    """
    r = np.asarray(r, dtype=float).reshape(-1, 3, 3)
    q = np.empty((len(r), 4))
    for i, m in enumerate(r):
        tr = m[0, 0] + m[1, 1] + m[2, 2]
        k = int(np.argmax([tr, m[0, 0], m[1, 1], m[2, 2]]))
        if k == 0:
            s = 2.0 * math.sqrt(1.0 + tr)
            q[i] = [(m[2, 1] - m[1, 2]) / s, (m[0, 2] - m[2, 0]) / s, (m[1, 0] - m[0, 1]) / s, s / 4]
        elif k == 1:
            s = 2.0 * math.sqrt(1.0 + m[0, 0] - m[1, 1] - m[2, 2])
            q[i] = [s / 4, (m[0, 1] + m[1, 0]) / s, (m[0, 2] + m[2, 0]) / s, (m[2, 1] - m[1, 2]) / s]
        elif k == 2:
            s = 2.0 * math.sqrt(1.0 + m[1, 1] - m[0, 0] - m[2, 2])
            q[i] = [(m[0, 1] + m[1, 0]) / s, s / 4, (m[1, 2] + m[2, 1]) / s, (m[0, 2] - m[2, 0]) / s]
        else:
            s = 2.0 * math.sqrt(1.0 + m[2, 2] - m[0, 0] - m[1, 1])
            q[i] = [(m[0, 2] + m[2, 0]) / s, (m[1, 2] + m[2, 1]) / s, s / 4, (m[1, 0] - m[0, 1]) / s]
    q[q[:, 3] < 0] *= -1
    return q / np.linalg.norm(q, axis=1, keepdims=True)


def yaw_quaternions(yaw):
    """Quaternions (N x 4, qx qy qz qw) of pure rotations about z by yaw (radians)."""
    yaw = np.asarray(yaw, dtype=float).reshape(-1)
    return np.stack([np.zeros_like(yaw), np.zeros_like(yaw), np.sin(yaw / 2), np.cos(yaw / 2)], axis=1)


@dataclass
class Trajectory:
    """A timed sequence of poses of one frame (base_link) in another (map or odom).

    stamps: (N,) seconds, strictly increasing; positions: (N, 3) metres;
    quaternions: (N, 4) unit quaternions, order qx qy qz qw.
    """

    stamps: np.ndarray
    positions: np.ndarray
    quaternions: np.ndarray
    source: str = "<memory>"

    def __post_init__(self):
        self.stamps = np.asarray(self.stamps, dtype=float).reshape(-1)
        self.positions = np.asarray(self.positions, dtype=float).reshape(-1, 3)
        q = np.asarray(self.quaternions, dtype=float).reshape(-1, 4)
        if not len(self.stamps) == len(self.positions) == len(q):
            raise ValueError(f"{self.source}: stamps, positions and quaternions differ in length")
        self.quaternions = q / np.linalg.norm(q, axis=1, keepdims=True)

    def __len__(self):
        return len(self.stamps)

    @property
    def yaw(self):
        """Yaw (radians) of each pose: heading of base_link x, from east, counter-clockwise."""
        x, y, z, w = self.quaternions.T
        return np.arctan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))

    def matrices(self):
        """The poses as homogeneous transforms, (N, 4, 4)."""
        t = np.tile(np.eye(4), (len(self), 1, 1))
        t[:, :3, :3] = quaternion_to_matrix(self.quaternions)
        t[:, :3, 3] = self.positions
        return t

    @classmethod
    def from_matrices(cls, stamps, matrices, source="<memory>"):
        """A trajectory from stamps and (N, 4, 4) homogeneous transforms."""
        m = np.asarray(matrices, dtype=float)
        return cls(stamps, m[:, :3, 3], matrix_to_quaternion(m[:, :3, :3]), source)

    def distances(self):
        """Cumulative 3D path length (metres) at each pose, starting at 0."""
        steps = np.linalg.norm(np.diff(self.positions, axis=0), axis=1)
        return np.concatenate([[0.0], np.cumsum(steps)])

    def subset(self, index):
        """The poses at the given indices (an index array or boolean mask)."""
        return Trajectory(self.stamps[index], self.positions[index], self.quaternions[index], self.source)


def _parse_line(path, number, line):
    fields = line.split()
    if len(fields) != 8:
        raise TumError(f"{path}:{number}: expected 8 values 't x y z qx qy qz qw', found {len(fields)}")
    try:
        values = [float(f) for f in fields]
    except ValueError:
        raise TumError(f"{path}:{number}: not a number in '{line.strip()}'") from None
    if not all(math.isfinite(v) for v in values):
        raise TumError(f"{path}:{number}: NaN or infinite value in '{line.strip()}'")
    if math.sqrt(sum(v * v for v in values[4:])) < 1e-9:
        raise TumError(f"{path}:{number}: the quaternion (qx qy qz qw) is zero")
    return values


def read_tum(path):
    """Reads a TUM file into a Trajectory. Raises TumError naming the file and line."""
    path = os.fspath(path)
    try:
        with open(path, encoding="utf-8") as f:
            lines = f.readlines()
    except OSError as e:
        raise TumError(f"{path}: cannot read: {e.strerror or e}") from None
    except UnicodeDecodeError:
        raise TumError(f"{path}: not a text file") from None
    rows, last_stamp = [], -math.inf
    for number, line in enumerate(lines, start=1):
        if not line.strip() or line.lstrip().startswith("#"):
            continue
        values = _parse_line(path, number, line)
        if values[0] <= last_stamp:
            raise TumError(f"{path}:{number}: stamp {values[0]:.9f} does not increase "
                           f"(previous {last_stamp:.9f})")
        last_stamp = values[0]
        rows.append(values)
    if not rows:
        raise TumError(f"{path}: no poses (the file is empty or only has comments)")
    a = np.array(rows)
    return Trajectory(a[:, 0], a[:, 1:4], a[:, 4:8], source=path)


def atomic_write_bytes(path, data):
    """Writes bytes to path atomically: a temporary file in the same folder, then os.replace,
    so a reader never sees half a file and a crash leaves the old one intact."""
    path = os.fspath(path)
    folder = os.path.dirname(os.path.abspath(path))
    fd, tmp = tempfile.mkstemp(prefix=".tmp_", dir=folder)
    try:
        with os.fdopen(fd, "wb") as f:
            f.write(data)
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)  # mkstemp makes 0600; give the usual mode
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise


def atomic_write_text(path, text):
    """Writes UTF-8 text to path atomically (see atomic_write_bytes)."""
    atomic_write_bytes(path, text.encode("utf-8"))


def write_tum(path, trajectory, header=None):
    """Writes a Trajectory as TUM, atomically; header lines become '#' comments."""
    lines = [f"# {h}\n" for h in (header.splitlines() if header else [])]
    for t, p, q in zip(trajectory.stamps, trajectory.positions, trajectory.quaternions):
        lines.append(f"{t:.9f} {p[0]:.6f} {p[1]:.6f} {p[2]:.6f} "
                     f"{q[0]:.9f} {q[1]:.9f} {q[2]:.9f} {q[3]:.9f}\n")
    atomic_write_text(path, "".join(lines))
