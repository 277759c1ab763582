"""WGS84 geodesy for the map frame: a local ENU tangent plane about a geodetic origin.

The map frame (DESIGN §2) is GeographicLib's LocalCartesian about the bundle's
``geo_origin``. Debian's Python geographiclib binding only carries the geodesic
solvers, not LocalCartesian, so this module re-derives it with numpy: geodetic ->
ECEF -> rotation into east/north/up at the origin, and the inverse. The C++ side
calls GeographicLib::LocalCartesian itself; both must agree to well under 1 mm.
"""
import numpy as np

#: WGS84 semi-major axis (m) and flattening.
WGS84_A = 6378137.0
WGS84_F = 1.0 / 298.257223563
WGS84_E2 = WGS84_F * (2.0 - WGS84_F)            # first eccentricity squared
WGS84_B = WGS84_A * (1.0 - WGS84_F)             # semi-minor axis
WGS84_EP2 = WGS84_E2 / (1.0 - WGS84_E2)         # second eccentricity squared


def geodetic_to_ecef(lat, lon, alt=0.0):
    """Geodetic latitude/longitude (deg) and ellipsoidal height (m) to ECEF (m)."""
    lat = np.radians(np.asarray(lat, dtype=float))
    lon = np.radians(np.asarray(lon, dtype=float))
    alt = np.asarray(alt, dtype=float)
    sin_lat = np.sin(lat)
    n = WGS84_A / np.sqrt(1.0 - WGS84_E2 * sin_lat * sin_lat)   # prime vertical radius
    x = (n + alt) * np.cos(lat) * np.cos(lon)
    y = (n + alt) * np.cos(lat) * np.sin(lon)
    z = (n * (1.0 - WGS84_E2) + alt) * sin_lat
    return x, y, z


def ecef_to_geodetic(x, y, z):
    """ECEF (m) to geodetic latitude/longitude (deg) and height (m).

    Bowring's parametric-latitude start followed by Newton-free fixed-point
    refinement of the latitude. Three refinements bring the error far below 1 um
    for any point within a few thousand km of the ellipsoid surface, which covers
    every map satloc can hold.
    """
    x = np.asarray(x, dtype=float)
    y = np.asarray(y, dtype=float)
    z = np.asarray(z, dtype=float)
    p = np.hypot(x, y)
    lon = np.arctan2(y, x)
    # Bowring (1976): a closed-form first estimate via the parametric latitude.
    beta = np.arctan2(z * WGS84_A, p * WGS84_B)
    lat = np.arctan2(z + WGS84_EP2 * WGS84_B * np.sin(beta) ** 3,
                     p - WGS84_E2 * WGS84_A * np.cos(beta) ** 3)
    for _ in range(3):
        beta = np.arctan2((1.0 - WGS84_F) * np.sin(lat), np.cos(lat))
        lat = np.arctan2(z + WGS84_EP2 * WGS84_B * np.sin(beta) ** 3,
                         p - WGS84_E2 * WGS84_A * np.cos(beta) ** 3)
    sin_lat = np.sin(lat)
    cos_lat = np.cos(lat)
    n = WGS84_A / np.sqrt(1.0 - WGS84_E2 * sin_lat * sin_lat)
    # This form of the height stays well conditioned at every latitude, poles included.
    alt = p * cos_lat + z * sin_lat - WGS84_A * WGS84_A / n
    return np.degrees(lat), np.degrees(lon), alt


class LocalCartesian:
    """East-north-up coordinates (m) about a WGS84 origin, as GeographicLib::LocalCartesian.

    ``forward`` and ``reverse`` accept scalars or numpy arrays (broadcast together)
    and return numpy values of the broadcast shape.
    """

    def __init__(self, lat0, lon0, alt0=0.0):
        if not (np.isfinite(lat0) and np.isfinite(lon0) and np.isfinite(alt0)):
            raise ValueError("LocalCartesian: origin must be finite, got (%r, %r, %r)"
                             % (lat0, lon0, alt0))
        if abs(lat0) > 90.0:
            raise ValueError("LocalCartesian: latitude %r outside [-90, 90]" % lat0)
        self.lat0, self.lon0, self.alt0 = float(lat0), float(lon0), float(alt0)
        self._origin_ecef = np.array(geodetic_to_ecef(self.lat0, self.lon0, self.alt0))
        phi, lam = np.radians(self.lat0), np.radians(self.lon0)
        sp, cp, sl, cl = np.sin(phi), np.cos(phi), np.sin(lam), np.cos(lam)
        # Rows are the east, north and up unit vectors at the origin, in ECEF.
        self._rot = np.array([[-sl, cl, 0.0],
                              [-sp * cl, -sp * sl, cp],
                              [cp * cl, cp * sl, sp]])

    def forward(self, lat, lon, alt=0.0):
        """Geodetic (deg, deg, m) to local (x east, y north, z up) in metres."""
        ecef = np.array(np.broadcast_arrays(*geodetic_to_ecef(lat, lon, alt)))
        d = ecef - self._origin_ecef.reshape((3,) + (1,) * (ecef.ndim - 1))
        enu = np.tensordot(self._rot, d, axes=1)
        return enu[0], enu[1], enu[2]

    def reverse(self, x, y, z=0.0):
        """Local (x east, y north, z up) in metres to geodetic (deg, deg, m)."""
        enu = np.array(np.broadcast_arrays(np.asarray(x, float), np.asarray(y, float),
                                           np.asarray(z, float)))
        ecef = np.tensordot(self._rot.T, enu, axes=1)
        ecef = ecef + self._origin_ecef.reshape((3,) + (1,) * (ecef.ndim - 1))
        return ecef_to_geodetic(ecef[0], ecef[1], ecef[2])
