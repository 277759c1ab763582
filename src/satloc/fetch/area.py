"""The area to fetch: a WGS84 box, its centre (the bundle's geo_origin) and its ENU bounds."""
import dataclasses
import math

import numpy as np

from satloc.fetch.client import FetchError
from satloc.fetch.mercator import MAX_LAT
from satloc.geo import LocalCartesian

EDGE_POINTS = 21


@dataclasses.dataclass
class Area:
    """lat0 < lat1 (south, north), lon0 < lon1 (west, east), degrees."""
    lat0: float
    lon0: float
    lat1: float
    lon1: float

    @property
    def centre(self):
        return (0.5 * (self.lat0 + self.lat1), 0.5 * (self.lon0 + self.lon1))


def _finite(*values):
    return all(isinstance(v, (int, float)) and math.isfinite(v) for v in values)


def area_from_bbox(lat0, lon0, lat1, lon1):
    """Validate a --bbox LAT0 LON0 LAT1 LON1 (south-west corner, then north-east)."""
    if not _finite(lat0, lon0, lat1, lon1):
        raise FetchError("--bbox: coordinates must be finite numbers")
    if not (-MAX_LAT <= lat0 <= MAX_LAT and -MAX_LAT <= lat1 <= MAX_LAT):
        raise FetchError("--bbox: latitudes must be within +/-%.4f (Web Mercator), got %g, %g"
                         % (MAX_LAT, lat0, lat1))
    if not (-180 <= lon0 <= 180 and -180 <= lon1 <= 180):
        raise FetchError("--bbox: longitudes must be within +/-180, got %g, %g" % (lon0, lon1))
    if lat0 >= lat1:
        raise FetchError("--bbox: inverted or empty: LAT0 %g must be south of LAT1 %g"
                         % (lat0, lat1))
    if lon0 >= lon1:
        raise FetchError("--bbox: inverted or empty: LON0 %g must be west of LON1 %g "
                         "(boxes across the antimeridian are not supported)" % (lon0, lon1))
    return Area(float(lat0), float(lon0), float(lat1), float(lon1))


def area_from_centre(lat, lon, width_m, height_m):
    """--centre LAT LON --size-m W H: the box spanned by +/-W/2 east and +/-H/2 north."""
    if not _finite(lat, lon, width_m, height_m) or width_m <= 0 or height_m <= 0:
        raise FetchError("--centre/--size-m: need finite numbers and sizes > 0 m")
    if abs(lat) > MAX_LAT or abs(lon) > 180:
        raise FetchError("--centre: %g, %g is out of range" % (lat, lon))
    lc = LocalCartesian(lat, lon, 0.0)
    lats, lons, _ = lc.reverse(np.array([-0.5, 0.5]) * width_m, np.array([-0.5, 0.5]) * height_m,
                               0.0)
    return area_from_bbox(float(lats[0]), float(lons[0]), float(lats[1]), float(lons[1]))


def enu_bounds(area, geo_origin, resolution):
    """(xmin, ymin, xmax, ymax) of the box's edges in the ENU frame, snapped outward."""
    t = np.linspace(0.0, 1.0, EDGE_POINTS)
    lat = np.concatenate([np.full_like(t, area.lat0), np.full_like(t, area.lat1),
                          area.lat0 + t * (area.lat1 - area.lat0),
                          area.lat0 + t * (area.lat1 - area.lat0)])
    lon = np.concatenate([area.lon0 + t * (area.lon1 - area.lon0),
                          area.lon0 + t * (area.lon1 - area.lon0),
                          np.full_like(t, area.lon0), np.full_like(t, area.lon1)])
    x, y, _ = LocalCartesian(*geo_origin).forward(lat, lon, 0.0)
    return (math.floor(x.min() / resolution) * resolution,
            math.floor(y.min() / resolution) * resolution,
            math.ceil(x.max() / resolution) * resolution,
            math.ceil(y.max() / resolution) * resolution)
