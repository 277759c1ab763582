"""Map bundles: the pixel/map/geo conventions, image formats and every error case."""
import os
import warnings

import cv2
import numpy as np
import pytest
from osgeo import gdal, osr

from satloc.geo import LocalCartesian
from satloc.mapbundle import BundleError, load_bundle, write_bundle, write_road

gdal.UseExceptions()
RES = 0.5
ORIGIN = (10.0, 20.0)
GEO = (40.52, -74.46, 15.0)


def synthetic_rgb(w=4, h=3):
    """Each pixel's colour encodes its column and row: R = 10 c, G = 10 r, B = 7."""
    rgb = np.zeros((h, w, 3), np.uint8)
    rgb[..., 0] = 10 * np.arange(w)[None, :]
    rgb[..., 1] = 10 * np.arange(h)[:, None]
    rgb[..., 2] = 7
    return rgb


@pytest.fixture
def bundle_dir(tmp_path):
    road = np.zeros((3, 4), bool)
    road[2, 0] = road[0, 3] = True                      # lower-left and upper-right pixels
    write_bundle(str(tmp_path), synthetic_rgb(), RES, ORIGIN, GEO, road=road)
    return tmp_path


def set_yaml(folder, **changes):
    """Rewrite map.yaml keys by text, to feed the loader exactly what a user might write."""
    path = os.path.join(folder, "map.yaml")
    lines = [ln for ln in open(path).read().splitlines()
             if ln.split(":")[0] not in changes]
    lines += ["%s: %s" % (k, v) for k, v in changes.items() if v is not None]
    open(path, "w").write("\n".join(lines) + "\n")


def test_round_trip_and_orientation(bundle_dir):
    b = load_bundle(str(bundle_dir))
    assert (b.width, b.height) == (4, 3)
    assert b.resolution == RES and b.origin == ORIGIN and b.geo_origin == GEO
    assert np.array_equal(b.satellite, synthetic_rgb())      # row 0 stays the top row
    assert b.satellite_valid.all()
    assert b.road[2, 0] and b.road[0, 3] and b.road.sum() == 2
    assert load_bundle(str(bundle_dir / "map.yaml")).width == 4    # the YAML path works too


def test_road_png_is_dark_road_on_white(bundle_dir):
    png = cv2.imread(str(bundle_dir / "road.png"), cv2.IMREAD_UNCHANGED)
    assert png.dtype == np.uint8 and png.ndim == 2
    assert png[2, 0] == 0 and png[0, 3] == 0 and png[1, 1] == 255


def test_known_pixel_to_map_both_ways(bundle_dir):
    b = load_bundle(str(bundle_dir))
    # Lower-left pixel (column 0, row H-1 = 2): its centre is origin + res/2.
    assert b.pixel_to_map(0, 2) == pytest.approx((10.25, 20.25))
    # Upper-right pixel (3, 0): centre at origin + (3.5, 2.5) * res.
    assert b.pixel_to_map(3, 0) == pytest.approx((11.75, 21.25))
    # The image's top-left corner (-0.5, -0.5) is the map's north-west corner.
    assert b.pixel_to_map(-0.5, -0.5) == pytest.approx((10.0, 21.5))
    assert b.map_to_pixel(10.25, 20.25) == pytest.approx((0.0, 2.0))
    assert b.map_to_pixel(11.75, 21.25) == pytest.approx((3.0, 0.0))
    u, v = np.array([[0.3, 1.7], [2.2, 3.9]]), np.array([[0.1, 2.9], [1.4, 0.0]])
    back = b.map_to_pixel(*b.pixel_to_map(u, v))
    assert np.allclose(back[0], u) and np.allclose(back[1], v)


def test_map_geo_round_trip(bundle_dir):
    b = load_bundle(str(bundle_dir))
    assert b.geo_to_map(GEO[0], GEO[1]) == pytest.approx((0.0, 0.0), abs=1e-6)
    x, y = np.array([0.0, 850.0, -1200.0]), np.array([0.0, -400.0, 2300.0])
    lat, lon = b.map_to_geo(x, y)
    assert lat[0] == pytest.approx(GEO[0], abs=1e-12) and lon[0] == pytest.approx(GEO[1], abs=1e-12)
    # map_to_geo returns the point on the ellipsoid (height 0), as the GeoTIFF warp assumes.
    ex, ey, ez = LocalCartesian(*GEO).forward(lat, lon, 0.0)
    assert np.allclose(ex, x, rtol=0, atol=1e-6) and np.allclose(ey, y, rtol=0, atol=1e-6)
    assert ez[2] == pytest.approx(-GEO[2] - (1200 ** 2 + 2300 ** 2) / (2 * 6.37e6), abs=0.01)
    bx, by = b.geo_to_map(lat, lon)
    assert np.allclose(bx, x, rtol=0, atol=1e-6) and np.allclose(by, y, rtol=0, atol=1e-6)
    # At another height the same (x, y) is a slightly different lat/lon, and back again.
    lat2, lon2 = b.map_to_geo(x, y, alt=300.0)
    assert np.abs(lat2 - lat).max() > 1e-8
    bx, by = b.geo_to_map(lat2, lon2, alt=300.0)
    assert np.allclose(bx, x, rtol=0, atol=1e-6) and np.allclose(by, y, rtol=0, atol=1e-6)


def test_validity_mask_becomes_alpha(tmp_path):
    valid = np.ones((3, 4), bool)
    valid[1, 2] = False
    write_bundle(str(tmp_path), synthetic_rgb(), RES, ORIGIN, GEO, satellite_valid=valid)
    b = load_bundle(str(tmp_path))
    assert np.array_equal(b.satellite_valid, valid) and b.road is None
    assert np.array_equal(b.satellite, synthetic_rgb())


def test_road_negate_and_write_road(bundle_dir):
    set_yaml(bundle_dir, road_negate="true")
    b = load_bundle(str(bundle_dir))
    assert b.road.sum() == 10 and not b.road[2, 0]      # bright pixels are road now
    set_yaml(bundle_dir, extra_note="'kept'")
    new_road = np.zeros((3, 4), bool)
    new_road[1] = True
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        write_road(str(bundle_dir), new_road)
        b = load_bundle(str(bundle_dir))
    assert np.array_equal(b.road, new_road)             # road_negate reset to false
    assert "extra_note: kept" in open(bundle_dir / "map.yaml").read()


def write_gdal(path, bands, driver, georef=None, options=()):
    """Write bands (list of HxW arrays) with GDAL; georef = (geotransform, EPSG)."""
    h, w = bands[0].shape
    dtype = gdal.GDT_UInt16 if bands[0].dtype == np.uint16 else gdal.GDT_Byte
    mem = gdal.GetDriverByName("MEM").Create("", w, h, len(bands), dtype)
    for i, band in enumerate(bands):
        mem.GetRasterBand(i + 1).WriteArray(band)
    if georef:
        mem.SetGeoTransform(georef[0])
        srs = osr.SpatialReference()
        srs.ImportFromEPSG(georef[1])
        mem.SetProjection(srs.ExportToWkt())
    gdal.GetDriverByName(driver).CreateCopy(str(path), mem, options=list(options))


@pytest.mark.parametrize("kind", ["grey16_png", "rgba_tif", "grey_jpeg", "nodata_tif"])
def test_image_formats(tmp_path, kind):
    rgb = synthetic_rgb(8, 6)
    write_bundle(str(tmp_path), rgb, RES, ORIGIN, GEO)
    grey = rgb[..., 0]
    expect_valid = np.ones((6, 8), bool)
    if kind == "grey16_png":
        write_gdal(tmp_path / "sat.png", [grey.astype(np.uint16) * 257], "PNG")
        expect = np.dstack([grey] * 3)
    elif kind == "rgba_tif":
        alpha = np.full((6, 8), 255, np.uint8)
        alpha[0, :3] = 0
        expect_valid = alpha > 0
        write_gdal(tmp_path / "sat.tif", [rgb[..., 0], rgb[..., 1], rgb[..., 2], alpha], "GTiff")
        expect = rgb
    elif kind == "grey_jpeg":
        flat = np.full((6, 8), 90, np.uint8)
        write_gdal(tmp_path / "sat.jpg", [flat], "JPEG", options=["QUALITY=100"])
        expect = np.full((6, 8, 3), 90, np.uint8)
    else:
        path = tmp_path / "sat.tif"
        write_gdal(path, [grey, grey, grey], "GTiff")
        ds = gdal.Open(str(path), gdal.GA_Update)
        for i in range(3):
            ds.GetRasterBand(i + 1).SetNoDataValue(0)     # column 0 has R = 0
        ds = None
        expect_valid[:, 0] = False
        expect = np.dstack([grey] * 3)
    name = [n for n in os.listdir(tmp_path) if n.startswith("sat.")][0]
    set_yaml(tmp_path, satellite=name)
    b = load_bundle(str(tmp_path))
    assert np.abs(b.satellite.astype(int) - expect).max() <= (2 if kind == "grey_jpeg" else 0)
    assert np.array_equal(b.satellite_valid, expect_valid)


def test_georeferenced_satellite_and_road_are_warped_onto_one_grid(tmp_path):
    # A 40x30 lat/lon raster of 1e-5 deg pixels (about 0.9 m x 1.1 m) around GEO.
    gt = (GEO[1] - 20e-5, 1e-5, 0.0, GEO[0] + 15e-5, 0.0, -1e-5)
    rgb = synthetic_rgb(40, 30)
    write_gdal(tmp_path / "sat.tif", [rgb[..., i] for i in range(3)], "GTiff", (gt, 4326))
    road = np.full((30, 40), 255, np.uint8)
    road[:, 20] = 0
    write_gdal(tmp_path / "road.tif", [road], "GTiff", (gt, 4326))
    write_bundle(str(tmp_path), synthetic_rgb(), 0.5, (0.0, 0.0), GEO)
    set_yaml(tmp_path, satellite="sat.tif", road="road.tif")
    with pytest.warns(UserWarning, match="'origin' .* ignored"):
        b = load_bundle(str(tmp_path))
    assert b.geo_origin == GEO
    lc = LocalCartesian(GEO[0], GEO[1])
    edge_lon = GEO[1] + np.linspace(-20e-5, 20e-5, 21)
    x_west, _, _ = lc.forward(GEO[0] + np.linspace(-15e-5, 15e-5, 21), GEO[1] - 20e-5)
    _, y_south, _ = lc.forward(GEO[0] - 15e-5, edge_lon)
    assert b.origin[0] == pytest.approx(np.floor(x_west.min() / 0.5) * 0.5, abs=1e-9)
    assert b.origin[1] == pytest.approx(np.floor(y_south.min() / 0.5) * 0.5, abs=1e-9)
    assert b.road.shape == (b.height, b.width)
    # Road column 20 spans lon GEO..GEO+1e-5, i.e. x in [0, x1): nearest-neighbour
    # resampling marks exactly the columns whose centres fall in there.
    x1, _, _ = lc.forward(GEO[0], GEO[1] + 1e-5)
    centres = b.pixel_to_map(np.arange(b.width), b.height // 2)[0]
    expected = np.nonzero((centres >= 0) & (centres < x1))[0]
    assert expected.size == 2
    assert np.array_equal(np.nonzero(b.road[b.height // 2])[0], expected)
    # The satellite's colour code survives: R = 10 * source column at the road column.
    assert set(b.satellite[b.height // 2, expected, 0]) <= set(range(195, 206))


def test_georeferenced_satellite_needs_no_origin(tmp_path):
    gt = (GEO[1] - 20e-5, 1e-5, 0.0, GEO[0] + 15e-5, 0.0, -1e-5)
    rgb = synthetic_rgb(40, 30)
    write_gdal(tmp_path / "sat.tif", [rgb[..., i] for i in range(3)], "GTiff", (gt, 4326))
    (tmp_path / "map.yaml").write_text("satellite: sat.tif\nresolution: 0.5\n")
    b = load_bundle(str(tmp_path))
    # geo_origin defaults to the footprint's centre, as import-geotiff does.
    assert b.geo_origin == pytest.approx((GEO[0], GEO[1], 0.0), abs=1e-12)
    assert b.map_to_pixel(0.0, 0.0) == pytest.approx((b.width / 2 - 0.5, b.height / 2 - 0.5),
                                                     abs=1.0)
    road = np.zeros((b.height, b.width), bool)
    road[3] = True
    write_road(str(tmp_path), road)                # keeps origin/geo_origin out of map.yaml
    assert "origin" not in (tmp_path / "map.yaml").read_text()
    assert np.array_equal(load_bundle(str(tmp_path)).road, road)


def test_paletted_road_png(bundle_dir):
    # A road map saved with a palette: index 0 = white, index 1 = black (road).
    index = np.zeros((3, 4), np.uint8)
    index[1, 1:3] = 1
    mem = gdal.GetDriverByName("MEM").Create("", 4, 3, 1, gdal.GDT_Byte)
    mem.GetRasterBand(1).WriteArray(index)
    table = gdal.ColorTable()
    table.SetColorEntry(0, (255, 255, 255, 255))
    table.SetColorEntry(1, (0, 0, 0, 255))
    mem.GetRasterBand(1).SetColorTable(table)
    gdal.GetDriverByName("PNG").CreateCopy(str(bundle_dir / "road.png"), mem)
    assert np.array_equal(load_bundle(str(bundle_dir)).road, index == 1)


# ---------------------------------------------------------------- errors
def expect_error(folder, *fragments, **kwargs):
    with pytest.raises(BundleError) as info:
        load_bundle(str(folder), **kwargs)
    for fragment in fragments:
        assert fragment in str(info.value), str(info.value)


def test_missing_files(tmp_path, bundle_dir):
    expect_error(tmp_path / "nowhere", "map.yaml not found")
    os.remove(bundle_dir / "satellite.png")
    expect_error(bundle_dir, "satellite.png", "satellite image not found")


def test_missing_road_file(bundle_dir):
    os.remove(bundle_dir / "road.png")
    expect_error(bundle_dir, "road.png", "road image not found")


def test_corrupt_and_truncated_png(bundle_dir):
    data = open(bundle_dir / "satellite.png", "rb").read()
    open(bundle_dir / "satellite.png", "wb").write(b"not a png at all" * 4)
    expect_error(bundle_dir, "satellite.png", "corrupt")
    big = synthetic_rgb(300, 200)
    big = np.random.default_rng(1).integers(0, 255, big.shape, dtype=np.uint8)
    cv2.imwrite(str(bundle_dir / "satellite.png"), big)
    data = open(bundle_dir / "satellite.png", "rb").read()
    open(bundle_dir / "satellite.png", "wb").write(data[:len(data) // 2])
    expect_error(bundle_dir, "satellite.png", "corrupt or truncated")


def test_other_gdal_formats_are_refused(bundle_dir):
    # A VRT opens other files (or URLs) named inside it: a bundle takes PNG, JPEG and GeoTIFF only.
    gdal.Translate(str(bundle_dir / "satellite.vrt"), str(bundle_dir / "satellite.png"), format="VRT")
    text = (bundle_dir / "map.yaml").read_text().replace("satellite.png", "satellite.vrt")
    (bundle_dir / "map.yaml").write_text(text)
    expect_error(bundle_dir, "satellite.vrt", "PNG, JPEG or GeoTIFF")


def test_size_mismatch(bundle_dir):
    cv2.imwrite(str(bundle_dir / "road.png"), np.full((3, 5), 255, np.uint8))
    expect_error(bundle_dir, "road.png is 5x3 px", "satellite.png is 4x3 px", "'road'")


@pytest.mark.parametrize("value, fragment", [("0", "must be > 0"), ("-1", "must be > 0"),
                                             ("abc", "must be a number"), (".nan", "number")])
def test_bad_resolution(bundle_dir, value, fragment):
    set_yaml(bundle_dir, resolution=value)
    expect_error(bundle_dir, "map.yaml", "'resolution'", fragment)


@pytest.mark.parametrize("key, value, fragment", [
    ("origin", "5", "'origin' must be a list"),
    ("origin", "[1, a, 0]", "'origin' must be a list"),
    ("origin", "[1, 2, 0.5]", "yaw must be 0"),
    ("geo_origin", "[40, -74]", "'geo_origin' must be a mapping"),
    ("geo_origin", "{lat: north, lon: 3}", "'geo_origin.lat' must be a number"),
    ("geo_origin", "{lat: 95, lon: 3}", "out of range"),
    ("road_negate", "3", "'road_negate' must be true or false"),
    ("satellite", "[a, b]", "'satellite' must be a file name"),
    ("satellite", None, "'satellite' is missing"),
    ("resolution", None, "'resolution' is missing"),
    ("origin", None, "'origin' is missing (needed: "),
    ("geo_origin", None, "'geo_origin' is missing (needed: "),
])
def test_wrong_types(bundle_dir, key, value, fragment):
    set_yaml(bundle_dir, **{key: value})
    expect_error(bundle_dir, "map.yaml", fragment)


def test_not_yaml(bundle_dir):
    open(bundle_dir / "map.yaml", "w").write("satellite: [unclosed\n")
    expect_error(bundle_dir, "map.yaml", "not valid YAML")
    open(bundle_dir / "map.yaml", "w").write("- a list\n")
    expect_error(bundle_dir, "map.yaml", "expected a mapping")


def test_image_over_the_size_limit(tmp_path):
    write_bundle(str(tmp_path), synthetic_rgb(20, 20), RES, ORIGIN, GEO)
    expect_error(tmp_path, "satellite.png", "20x20", "limit of 10", max_side=10)
    assert load_bundle(str(tmp_path), max_side=20).width == 20


def test_unknown_key_warns(bundle_dir):
    set_yaml(bundle_dir, negate=0)
    with pytest.warns(UserWarning, match="unknown key 'negate'"):
        load_bundle(str(bundle_dir))


def test_write_rejects_bad_arrays(tmp_path):
    with pytest.raises(BundleError, match="HxWx3 uint8"):
        write_bundle(str(tmp_path), np.zeros((3, 4), np.uint8), RES, ORIGIN, GEO)
    with pytest.raises(BundleError, match="road"):
        write_bundle(str(tmp_path), synthetic_rgb(), RES, ORIGIN, GEO, road=np.zeros((2, 2)))
    with pytest.raises(BundleError, match="resolution"):
        write_bundle(str(tmp_path), synthetic_rgb(), 0.0, ORIGIN, GEO)
    assert not os.path.exists(tmp_path / "map.yaml")
