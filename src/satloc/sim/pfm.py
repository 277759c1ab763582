"""Portable float map (PFM) files: the ground-truth disparity format.

A tiny writer and reader of our own, because OpenCV's PFM support depends on its build
and writes big-endian on some: here the header is ``Pf`` (one channel), the size, and a
negative scale (little-endian floats); rows are stored bottom to top, per the PFM spec.
"""
import numpy as np


class PfmError(ValueError):
    pass


def write_pfm(path, image):
    image = np.asarray(image, dtype=np.float32)
    if image.ndim != 2:
        raise PfmError('%s: only single-channel images are written' % path)
    h, w = image.shape
    with open(path, 'wb') as f:
        f.write(b'Pf\n%d %d\n-1.0\n' % (w, h))
        f.write(np.ascontiguousarray(image[::-1]).astype('<f4').tobytes())


def read_pfm(path):
    with open(path, 'rb') as f:
        data = f.read()
    parts = data.split(b'\n', 3)
    if len(parts) < 4 or parts[0] not in (b'Pf', b'PF'):
        raise PfmError('%s: not a PFM file' % path)
    try:
        w, h = (int(v) for v in parts[1].split())
        scale = float(parts[2])
    except ValueError:
        raise PfmError('%s: bad PFM header' % path)
    channels = 3 if parts[0] == b'PF' else 1
    dtype = '<f4' if scale < 0 else '>f4'
    count = w * h * channels
    pixels = np.frombuffer(parts[3], dtype=dtype, count=count) if len(parts[3]) >= 4 * count else None
    if pixels is None:
        raise PfmError('%s: truncated PFM data' % path)
    shape = (h, w) if channels == 1 else (h, w, 3)
    return pixels.reshape(shape)[::-1].astype(np.float32)
