"""Web Mercator (EPSG:3857) tiling, as XYZ tile servers and the Static Maps API use it.

World pixel coordinates at zoom z: the whole world is ``tile * 2**z`` pixels a side,
x from lon -180 east, y from lat +85.05 south; pixel centres at half-integers here,
i.e. a coordinate is a position in pixel *edges* (tile (x, y) spans [256x, 256x+256)).
"""
import math

import numpy as np

EARTH_RADIUS = 6378137.0                  # the sphere of EPSG:3857 (WGS84 semi-major axis)
MAX_LAT = 85.0511287798066                # atan(sinh(pi)): the square world's edge
HALF_WORLD_M = math.pi * EARTH_RADIUS


def world_size(zoom, tile=256):
    return tile * 2.0 ** zoom


def latlon_to_world(lat, lon, zoom, tile=256):
    """(lat, lon) degrees -> world pixel (x, y) at ``zoom``."""
    lat = np.radians(np.clip(np.asarray(lat, float), -MAX_LAT, MAX_LAT))
    size = world_size(zoom, tile)
    x = (np.asarray(lon, float) + 180.0) / 360.0 * size
    y = (1.0 - np.log(np.tan(lat) + 1.0 / np.cos(lat)) / math.pi) / 2.0 * size
    return x, y


def world_to_latlon(x, y, zoom, tile=256):
    """World pixel (x, y) at ``zoom`` -> (lat, lon) degrees."""
    size = world_size(zoom, tile)
    lon = np.asarray(x, float) / size * 360.0 - 180.0
    lat = np.degrees(np.arctan(np.sinh(math.pi * (1.0 - 2.0 * np.asarray(y, float) / size))))
    return lat, lon


def world_to_epsg3857(x, y, zoom, tile=256):
    """World pixel -> EPSG:3857 metres."""
    m_per_px = 2.0 * HALF_WORLD_M / world_size(zoom, tile)
    return x * m_per_px - HALF_WORLD_M, HALF_WORLD_M - y * m_per_px


def ground_resolution(lat, zoom, tile=256):
    """Metres on the ground per world pixel at latitude ``lat`` (Mercator scale 1/cos)."""
    return 2.0 * HALF_WORLD_M * math.cos(math.radians(lat)) / world_size(zoom, tile)


def zoom_for_resolution(resolution, lats, tile=256, max_zoom=23):
    """Smallest zoom whose pixels are at most ``resolution`` m everywhere in ``lats``.

    The coarsest pixels are nearest the equator, so the latitude of smallest |lat| decides.
    """
    lat = min((abs(v) for v in lats), default=0.0)
    if lats and min(lats) < 0 < max(lats):
        lat = 0.0
    for z in range(max_zoom + 1):
        if ground_resolution(lat, z, tile) <= resolution:
            return z
    raise ValueError("no zoom up to %d gives %g m/px" % (max_zoom, resolution))
