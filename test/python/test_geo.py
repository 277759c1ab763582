"""LocalCartesian (satloc.geo) against closed-form values, PROJ, and its own inverse."""
import math

import numpy as np
import pytest
from osgeo import osr

from satloc.geo import WGS84_A, WGS84_E2, LocalCartesian, ecef_to_geodetic, geodetic_to_ecef

WGS84_B = 6356752.314245179   # semi-minor axis, as tabulated for WGS84


def test_ecef_of_known_points():
    assert np.allclose(geodetic_to_ecef(0.0, 0.0, 0.0), (WGS84_A, 0.0, 0.0), atol=1e-9)
    assert np.allclose(geodetic_to_ecef(0.0, 90.0, 100.0), (0.0, WGS84_A + 100.0, 0.0), atol=1e-8)
    assert np.allclose(geodetic_to_ecef(90.0, 0.0, 0.0), (0.0, 0.0, WGS84_B), atol=1e-6)
    assert np.allclose(geodetic_to_ecef(-90.0, 0.0, 10.0), (0.0, 0.0, -WGS84_B - 10.0), atol=1e-6)


def test_origin_maps_to_zero_and_back():
    lc = LocalCartesian(36.2388627, -115.1688726, 612.0)
    assert np.allclose(lc.forward(36.2388627, -115.1688726, 612.0), 0.0, atol=1e-9)
    lat, lon, alt = lc.reverse(0.0, 0.0, 0.0)
    assert (lat, lon) == pytest.approx((36.2388627, -115.1688726), abs=1e-12)
    assert alt == pytest.approx(612.0, abs=1e-6)


def test_one_km_east_on_the_equator():
    # On the equator the ellipsoid section is a circle of radius a: a point at
    # longitude dl has ECEF (a cos dl, a sin dl, 0), so ENU = (a sin dl, 0, a cos dl - a).
    dl = math.asin(1000.0 / WGS84_A)
    x, y, z = LocalCartesian(0.0, 0.0).forward(0.0, math.degrees(dl))
    assert x == pytest.approx(1000.0, abs=1e-6)
    assert y == pytest.approx(0.0, abs=1e-6)
    assert z == pytest.approx(WGS84_A * math.cos(dl) - WGS84_A, abs=1e-6)   # about -7.8 cm


def test_one_km_north_along_the_meridian():
    # Textbook meridian-ellipse formulas (p = N cos(lat), z = N (1 - e2) sin(lat)),
    # rotated by hand into the origin's north/up axes.
    lat0, lat1 = 40.52, 40.529

    def meridian(lat):
        s = math.sin(math.radians(lat))
        n = WGS84_A / math.sqrt(1 - WGS84_E2 * s * s)
        return n * math.cos(math.radians(lat)), n * (1 - WGS84_E2) * s

    (p0, z0), (p1, z1) = meridian(lat0), meridian(lat1)
    s0, c0 = math.sin(math.radians(lat0)), math.cos(math.radians(lat0))
    north = -(p1 - p0) * s0 + (z1 - z0) * c0
    up = (p1 - p0) * c0 + (z1 - z0) * s0
    x, y, z = LocalCartesian(lat0, -74.46).forward(lat1, -74.46)
    assert north == pytest.approx(998.9, abs=1.0)          # 0.009 deg of latitude
    assert (x, y, z) == pytest.approx((0.0, north, up), abs=1e-6)


def test_agrees_with_proj_ellipsoidal_orthographic():
    # For points on the ellipsoid, PROJ's +proj=ortho gives the tangent plane's east/north.
    lat0, lon0 = 36.2388627, -115.1688726
    srs = osr.SpatialReference()
    srs.ImportFromProj4("+proj=ortho +lat_0=%r +lon_0=%r +x_0=0 +y_0=0 +ellps=WGS84 +units=m "
                        "+no_defs" % (lat0, lon0))
    geo = osr.SpatialReference()
    geo.ImportFromEPSG(4326)
    for s in (srs, geo):
        s.SetAxisMappingStrategy(osr.OAMS_TRADITIONAL_GIS_ORDER)
    to_ortho = osr.CoordinateTransformation(geo, srs)
    rng = np.random.default_rng(7)
    lats = lat0 + rng.uniform(-0.2, 0.2, 50)
    lons = lon0 + rng.uniform(-0.2, 0.2, 50)
    expected = np.array(to_ortho.TransformPoints(np.column_stack([lons, lats]).tolist()))
    x, y, _ = LocalCartesian(lat0, lon0).forward(lats, lons, 0.0)
    assert np.max(np.abs(x - expected[:, 0])) < 1e-3
    assert np.max(np.abs(y - expected[:, 1])) < 1e-3


def test_round_trips_below_a_millimetre():
    rng = np.random.default_rng(3)
    for lat0, lon0 in ((40.52, -74.46), (-33.9, 151.2), (78.2, 15.6), (0.0, 179.9)):
        lc = LocalCartesian(lat0, lon0, 30.0)
        lat = lat0 + rng.uniform(-0.4, 0.4, 200)
        lon = lon0 + rng.uniform(-0.4, 0.4, 200)
        alt = rng.uniform(-100.0, 3000.0, 200)
        x, y, z = lc.forward(lat, lon, alt)
        back = np.array(lc.forward(*lc.reverse(x, y, z)))
        assert np.max(np.abs(back - np.array([x, y, z]))) < 1e-3
        lat2, lon2, alt2 = lc.reverse(x, y, z)
        assert np.max(np.abs(lat2 - lat)) < 1e-8           # about 1 mm
        assert np.max(np.abs(((lon2 - lon) + 180) % 360 - 180)) < 1e-8
        assert np.max(np.abs(alt2 - alt)) < 1e-3


def test_ecef_inverse_far_from_the_surface():
    lat, lon, alt = ecef_to_geodetic(*geodetic_to_ecef(89.9, 12.0, 20000.0))
    assert (lat, lon, alt) == pytest.approx((89.9, 12.0, 20000.0), abs=1e-7)


def test_vectorised_shapes():
    lc = LocalCartesian(10.0, 20.0)
    grid = np.full((3, 4), 10.001)
    x, y, z = lc.forward(grid, 20.0)
    assert x.shape == y.shape == z.shape == (3, 4)
    lat, lon, alt = lc.reverse(np.zeros((2, 5)), 1.0)
    assert lat.shape == (2, 5)


def test_rejects_a_bad_origin():
    with pytest.raises(ValueError, match="latitude"):
        LocalCartesian(91.0, 0.0)
    with pytest.raises(ValueError, match="finite"):
        LocalCartesian(float("nan"), 0.0)
