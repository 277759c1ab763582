"""maps import-geotiff on the real SpaceNet Vegas tile (EPSG:4326, pixels not square)."""
import json
import math
import os
import subprocess

import cv2
import numpy as np
import pytest
from osgeo import gdal, osr

from satloc import geotiff
from satloc.geo import WGS84_A, WGS84_E2
from satloc.mapbundle import load_bundle, write_bundle

REPO = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
SHARED = os.environ.get("SATLOC_SHARED_DATA", os.path.join(REPO, "..", "shared", "data"))
VEGAS = os.path.join(SHARED, "spacenet_vegas_img0")
TIF = os.path.join(VEGAS, "RGB-PanSharpen_AOI_2_Vegas_img0.tif")
GEOJSON = os.path.join(VEGAS, "AOI_2_Vegas_img0.geojson")
MAPS = os.path.join(REPO, "scripts", "maps")
RES = 0.25

needs_vegas = pytest.mark.skipif(not (os.path.isfile(TIF) and os.path.isfile(GEOJSON)),
                                 reason="shared Vegas tile missing: %s" % VEGAS)


def road_vertices():
    with open(GEOJSON) as f:
        feats = json.load(f)["features"]
    pts = np.concatenate([np.asarray(ft["geometry"]["coordinates"], float) for ft in feats])
    return pts[:, 0], pts[:, 1]          # lon, lat


def wgs84():
    srs = osr.SpatialReference()
    srs.ImportFromEPSG(4326)
    srs.SetAxisMappingStrategy(osr.OAMS_TRADITIONAL_GIS_ORDER)
    return srs


def bilinear(image, u, v):
    """Sample a grey image at pixel-centre coordinates (u, v) (OpenCV's convention, as ours)."""
    return cv2.remap(image.astype(np.float32), u.astype(np.float32).reshape(1, -1),
                     v.astype(np.float32).reshape(1, -1), cv2.INTER_LINEAR).ravel()


@pytest.fixture(scope="module")
def vegas(tmp_path_factory):
    if not os.path.isfile(TIF):
        pytest.skip("shared Vegas tile missing: %s" % TIF)
    folder = str(tmp_path_factory.mktemp("vegas"))
    result = geotiff.import_geotiff(TIF, RES)
    write_bundle(folder, result.rgb, result.resolution, result.origin, result.geo_origin,
                 satellite_valid=result.valid)
    return result, load_bundle(folder)


@needs_vegas
def test_square_pixels_and_footprint_size(vegas):
    result, bundle = vegas
    gt = result.geotransform
    assert gt[1] == RES and gt[5] == -RES and gt[2] == gt[4] == 0.0
    # The footprint's true extent from the radii of curvature at the centre latitude:
    # east-west N cos(lat) dlon, north-south M dlat (1300 px of 2.7e-6 deg).
    lat = math.radians(36.2406177 - 650 * 2.7e-6)
    s2 = math.sin(lat) ** 2
    n = WGS84_A / math.sqrt(1 - WGS84_E2 * s2)
    m = WGS84_A * (1 - WGS84_E2) / (1 - WGS84_E2 * s2) ** 1.5
    dang = math.radians(1300 * 2.7e-6)
    width_m, height_m = n * math.cos(lat) * dang, m * dang
    assert width_m == pytest.approx(1300 * 0.2425, rel=0.01)      # about 0.24 m/px east-west
    assert height_m == pytest.approx(1300 * 0.300, rel=0.01)      # about 0.30 m/px north-south
    # Outward snapping adds at most one pixel a side.
    assert width_m / RES <= bundle.width <= width_m / RES + 2.01
    assert height_m / RES <= bundle.height <= height_m / RES + 2.01
    assert bundle.satellite_valid.mean() > 0.99


@needs_vegas
def test_default_geo_origin_is_the_footprint_centre(vegas):
    result, bundle = vegas
    assert bundle.geo_origin[0] == pytest.approx(36.2406177 - 650 * 2.7000000769e-6, abs=1e-10)
    assert bundle.geo_origin[1] == pytest.approx(-115.1706276 + 650 * 2.7e-6, abs=1e-10)
    # The centre lies near the middle of the grid (the map frame's (0, 0)).
    u, v = bundle.map_to_pixel(0.0, 0.0)
    assert abs(u - bundle.width / 2) < 2 and abs(v - bundle.height / 2) < 2


@needs_vegas
def test_road_vertices_agree_with_gdal(vegas):
    result, bundle = vegas
    lon, lat = road_vertices()
    # Through the bundle: LocalCartesian about geo_origin, then the pixel convention.
    u, v = bundle.map_to_pixel(*bundle.geo_to_map(lat, lon))
    # Through GDAL alone: OSR to the warped dataset's SRS, then its inverse geotransform
    # (GDAL pixel coordinates put pixel centres at +0.5).
    dst = osr.SpatialReference()
    dst.ImportFromWkt(result.srs_wkt)
    dst.SetAxisMappingStrategy(osr.OAMS_TRADITIONAL_GIS_ORDER)
    xy = np.array(osr.CoordinateTransformation(wgs84(), dst).TransformPoints(
        np.column_stack([lon, lat]).tolist()))
    inv = gdal.InvGeoTransform(result.geotransform)
    gu = inv[0] + xy[:, 0] * inv[1] + xy[:, 1] * inv[2] - 0.5
    gv = inv[3] + xy[:, 0] * inv[4] + xy[:, 1] * inv[5] - 0.5
    err = np.hypot(u - gu, v - gv)
    assert len(err) > 100
    print("vertices: %d, bundle vs GDAL max %.2e px" % (len(err), err.max()))
    assert err.max() < 0.5
    assert err.max() < 0.01        # in fact the two agree to the millimetre


@needs_vegas
def test_image_content_is_where_the_bundle_says(vegas):
    _, bundle = vegas
    lon, lat = road_vertices()
    src = gdal.Open(TIF)
    src_grey = cv2.cvtColor(np.moveaxis(src.ReadAsArray()[:3], 0, -1), cv2.COLOR_RGB2GRAY)
    inv = gdal.InvGeoTransform(src.GetGeoTransform())
    su = inv[0] + lon * inv[1] + lat * inv[2] - 0.5
    sv = inv[3] + lon * inv[4] + lat * inv[5] - 0.5
    original = bilinear(src_grey, su, sv)
    grey = cv2.cvtColor(bundle.satellite, cv2.COLOR_RGB2GRAY)
    u, v = bundle.map_to_pixel(*bundle.geo_to_map(lat, lon))
    inside = (u > 5) & (v > 5) & (u < bundle.width - 6) & (v < bundle.height - 6)
    assert inside.sum() > 100
    diff = np.abs(bilinear(grey, u, v) - original)[inside].mean()
    shifted = [np.abs(bilinear(grey, u + du, v + dv) - original)[inside].mean()
               for du, dv in ((4, 0), (-4, 0), (0, 4), (0, -4))]
    print("content: mean |diff| %.2f grey levels, shifted by 4 px: %s" % (diff, shifted))
    assert diff < 4.0
    assert min(shifted) > 2.0 * diff


@needs_vegas
def test_projected_crs_gives_the_same_map(vegas, tmp_path):
    # The same tile reprojected to UTM 11N (metres) must import onto the same grid.
    result, bundle = vegas
    utm = str(tmp_path / "utm.tif")
    gdal.Warp(utm, TIF, dstSRS="EPSG:32611", xRes=0.3, yRes=0.3, resampleAlg="bilinear")
    again = geotiff.import_geotiff(utm, RES, geo_origin=bundle.geo_origin[:2])
    # Both grids are snapped to multiples of RES in the same ENU frame: whole-pixel offsets.
    for o_again, o_bundle in zip(again.origin, bundle.origin):
        assert (o_again - o_bundle) / RES == pytest.approx(round((o_again - o_bundle) / RES), abs=1e-9)
        assert abs(o_again - o_bundle) < 20.0
    ha, wa = again.valid.shape
    x_lo, x_hi = max(again.origin[0], bundle.origin[0]), min(again.origin[0] + wa * RES,
                                                             bundle.origin[0] + bundle.width * RES)
    y_lo, y_hi = max(again.origin[1], bundle.origin[1]), min(again.origin[1] + ha * RES,
                                                             bundle.origin[1] + bundle.height * RES)

    def crop(rgb, origin, height):
        c0 = int(round((x_lo - origin[0]) / RES))
        r0 = int(round((origin[1] + height * RES - y_hi) / RES))
        return rgb[r0:r0 + int(round((y_hi - y_lo) / RES)),
                   c0:c0 + int(round((x_hi - x_lo) / RES))].astype(int)

    a, b = crop(again.rgb, again.origin, ha), crop(bundle.satellite, bundle.origin, bundle.height)
    assert a.shape == b.shape and a.shape[0] > 1000
    h, w = a.shape[0] - 10, a.shape[1] - 10
    diff = np.abs(a[10:h, 10:w] - b[10:h, 10:w]).mean()
    shifted = np.abs(a[10:h, 12:w + 2] - b[10:h, 10:w]).mean()
    print("UTM vs lat/lon source: mean |diff| %.2f, shifted by 2 px %.2f" % (diff, shifted))
    assert diff < 6.0 and shifted > 1.5 * diff


@needs_vegas
def test_cli_import_and_summary(tmp_path):
    out = tmp_path / "bundle"
    run = subprocess.run([MAPS, "import-geotiff", TIF, "--out", str(out), "--resolution", "0.5",
                          "--geo-origin", "36.2388", "-115.1689"],
                         capture_output=True, text=True, timeout=120)
    assert run.returncode == 0, run.stderr
    assert "0.5 m/px" in run.stdout and "36.23880000" in run.stdout
    b = load_bundle(str(out))
    assert b.geo_origin == (36.2388, -115.1689, 0.0) and b.road is None
    assert b.resolution == 0.5 and abs(b.width - 1264 / 2) <= 2


@pytest.mark.parametrize("args, fragment", [
    (["missing.tif", "--resolution", "1"], "missing.tif: input image not found"),
    (["bad.tif", "--resolution", "1"], "bad.tif: input image is corrupt"),
    (["plain.png", "--resolution", "1"], "plain.png: input has no georeference"),
    ([TIF, "--resolution", "-2"], "resolution must be > 0"),
    ([TIF, "--resolution", "0.001"], "over the limit of 20000"),
    ([TIF, "--resolution", "1", "--geo-origin", "95", "0"], "out of range"),
])
def test_cli_errors(tmp_path, args, fragment):
    if TIF in args and not os.path.isfile(TIF):
        pytest.skip("shared Vegas tile missing: %s" % TIF)
    (tmp_path / "bad.tif").write_bytes(b"II*\x00garbage")
    cv2.imwrite(str(tmp_path / "plain.png"), np.zeros((4, 4), np.uint8))
    run = subprocess.run([MAPS, "import-geotiff"] + args + ["--out", str(tmp_path / "b")],
                         capture_output=True, text=True, cwd=str(tmp_path), timeout=60)
    assert run.returncode == 2
    assert run.stderr.startswith("maps: error: ") and fragment in run.stderr, run.stderr
    assert "Traceback" not in run.stderr
    assert not (tmp_path / "b" / "map.yaml").exists()
