"""maps rasterize-roads: real GeoJSON (SpaceNet Vegas) and OSM (XML and bz2) into road masks."""
import bz2
import json
import os
import subprocess
import xml.etree.ElementTree as ET

import cv2
import numpy as np
import pytest

from satloc import geotiff, roads
from satloc.geo import LocalCartesian
from satloc.mapbundle import load_bundle, write_bundle

REPO = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
SHARED = os.environ.get("SATLOC_SHARED_DATA", os.path.join(REPO, "..", "shared", "data"))
TIF = os.path.join(SHARED, "spacenet_vegas_img0", "RGB-PanSharpen_AOI_2_Vegas_img0.tif")
GEOJSON = os.path.join(SHARED, "spacenet_vegas_img0", "AOI_2_Vegas_img0.geojson")
SMALL_OSM = os.path.join(SHARED, "osm", "small_area.osm")
OAKLAND = os.path.join(SHARED, "osm", "West-Oakland.osm.bz2")
MAPS = os.path.join(REPO, "scripts", "maps")
RES = 0.25


def need(*paths):
    missing = [p for p in paths if not os.path.isfile(p)]
    if missing:
        pytest.skip("shared data missing: %s" % ", ".join(missing))


@pytest.fixture(scope="module")
def vegas_import():
    need(TIF, GEOJSON)
    return geotiff.import_geotiff(TIF, RES)


@pytest.fixture
def vegas_bundle(vegas_import, tmp_path):
    r = vegas_import
    write_bundle(str(tmp_path), r.rgb, r.resolution, r.origin, r.geo_origin, satellite_valid=r.valid)
    return str(tmp_path)


@pytest.fixture(scope="module")
def vegas_mask(vegas_import, tmp_path_factory):
    folder = str(tmp_path_factory.mktemp("vegas_roads"))
    r = vegas_import
    write_bundle(folder, r.rgb, r.resolution, r.origin, r.geo_origin, satellite_valid=r.valid)
    mask, summary = roads.rasterize_roads(GEOJSON, folder)
    return load_bundle(folder), mask, summary


def geojson_features():
    with open(GEOJSON) as f:
        return json.load(f)["features"]


def test_width_rules():
    assert roads.parse_width("7.5 m") == 7.5 and roads.parse_width("3,5") == 3.5
    assert roads.parse_width("24 ft") == pytest.approx(7.3152)
    assert roads.parse_width("wide") is None and roads.parse_width("0") is None
    assert roads.parse_lanes("2;3") == 3 and roads.parse_lanes("x") is None
    assert roads.road_width("motorway", {}) == 14.0                  # 2 x 2 lanes of 3.5 m
    assert roads.road_width("primary", {}) == 7.0
    assert roads.road_width("residential", {}) == 6.0                # 2 lanes of 3 m
    assert roads.road_width("service", {}) == 3.5
    assert roads.road_width("primary_link", {}) == 3.5
    assert roads.road_width("residential", {"lanes": "3"}) == 10.5
    assert roads.road_width("residential", {"lanes": "3"}, lane_width=3.0) == 9.0
    assert roads.road_width("primary", {"lanes": "4", "width": "8"}) == 8.0   # width wins


def test_vegas_vertices_are_road_and_far_pixels_are_not(vegas_mask):
    bundle, mask, summary = vegas_mask
    assert np.array_equal(bundle.road, mask)            # road.png + map.yaml were written
    assert summary["lines"] == 38
    centre = np.zeros(mask.shape, np.uint8)
    hits = 0
    for feat in geojson_features():
        lon, lat = np.asarray(feat["geometry"]["coordinates"], float).T
        u, v = bundle.map_to_pixel(*bundle.geo_to_map(lat, lon))
        px = np.round(np.column_stack([u, v])).astype(np.int32)
        inside = (px[:, 0] >= 0) & (px[:, 1] >= 0) & (px[:, 0] < mask.shape[1]) & \
                 (px[:, 1] < mask.shape[0])
        assert mask[px[inside, 1], px[inside, 0]].all()
        hits += inside.sum()
        cv2.polylines(centre, [px], False, 255, 1)
    assert hits > 100
    # Independent distances from the centre-lines: nothing 20 m (80 px) away is road.
    dist = cv2.distanceTransform((centre == 0).astype(np.uint8), cv2.DIST_L2, 5)
    far = dist > 20.0 / RES
    assert far.mean() > 0.2 and not mask[far].any()


@pytest.mark.parametrize("lanes, lane_width", [(1, 3.5), (3, 3.5), (1, 3.0)])
def test_width_across_a_straight_segment(vegas_import, vegas_mask, lanes, lane_width):
    bundle = vegas_mask[0]
    # The longest straight (two-vertex) feature with that lane count.
    feats = [f for f in geojson_features() if int(f["properties"]["lane_number"]) == lanes
             and len(f["geometry"]["coordinates"]) == 2]
    if not feats:
        feats = [f for f in geojson_features() if int(f["properties"]["lane_number"]) == lanes]
    lon, lat = np.asarray(max(feats, key=lambda f: f["properties"]["origlen"])
                          ["geometry"]["coordinates"], float)[:2].T
    line = roads.RoadLine("unclassified", lanes * lane_width, lon, lat)
    mask = roads.rasterize_lines(bundle, [line])
    u, v = bundle.map_to_pixel(*bundle.geo_to_map(lat, lon))
    p, q = np.array([u[0], v[0]]), np.array([u[1], v[1]])
    d = (q - p) / np.linalg.norm(q - p)
    # Road pixels in the middle 80 % of the segment, divided by that length, give the width.
    ys, xs = np.nonzero(mask)
    along = (xs - p[0]) * d[0] + (ys - p[1]) * d[1]
    length = np.linalg.norm(q - p)
    middle = (along > 0.1 * length) & (along < 0.9 * length)
    width_px = middle.sum() / (0.8 * length)
    print("width of a %d-lane road at %.1f m/lane: %.2f px (expected %.1f)"
          % (lanes, lane_width, width_px, lanes * lane_width / RES))
    assert length > 100
    assert width_px == pytest.approx(lanes * lane_width / RES, abs=1.0)


def test_class_filter(vegas_bundle):
    primary, summary = roads.rasterize_roads(GEOJSON, vegas_bundle, classes=["primary"])
    everything = load_bundle(vegas_bundle).road
    assert summary["lines"] == 2 and summary["skipped"] == 36
    assert primary.any() and np.array_equal(primary, everything)     # map.yaml updated
    allroads, _ = roads.rasterize_roads(GEOJSON, vegas_bundle, write=False)
    assert not (primary & ~allroads).any() and allroads.sum() > 2 * primary.sum()


def osm_ways(path):
    """Drivable ways' (lat, lon) vertices, parsed independently of pyosmium."""
    opener = bz2.open if path.endswith(".bz2") else open
    with opener(path, "rb") as f:
        root = ET.parse(f).getroot()
    nodes = {n.get("id"): (float(n.get("lat")), float(n.get("lon"))) for n in root.iter("node")}
    ways = []
    for w in root.iter("way"):
        tags = {t.get("k"): t.get("v") for t in w.iter("tag")}
        if tags.get("highway") in roads.DRIVABLE_CLASSES:
            ways.append([nodes[nd.get("ref")] for nd in w.iter("nd") if nd.get("ref") in nodes])
    return ways, nodes


def white_bundle(folder, nodes, res):
    """A bundle with a white satellite image covering every node of an OSM file, plus 20 m."""
    lat, lon = np.array(list(nodes.values())).T
    lat0, lon0 = (lat.min() + lat.max()) / 2, (lon.min() + lon.max()) / 2
    x, y, _ = LocalCartesian(lat0, lon0).forward(lat, lon)
    x0, y0 = np.floor((x.min() - 20) / res) * res, np.floor((y.min() - 20) / res) * res
    w, h = int(np.ceil((x.max() + 20 - x0) / res)), int(np.ceil((y.max() + 20 - y0) / res))
    write_bundle(folder, np.full((h, w, 3), 255, np.uint8), res, (x0, y0), (lat0, lon0, 0.0))


@pytest.mark.parametrize("path, res", [(SMALL_OSM, 0.5), (OAKLAND, 1.0)])
def test_osm_files_rasterize(tmp_path, path, res):
    need(path)
    ways, nodes = osm_ways(path)
    assert len(ways) >= 5
    white_bundle(str(tmp_path), nodes, res)
    mask, summary = roads.rasterize_roads(path, str(tmp_path))
    bundle = load_bundle(str(tmp_path))
    assert np.array_equal(bundle.road, mask) and mask.mean() > 0.01
    count = 0
    for way in ways:
        lat, lon = np.array(way).T
        u, v = bundle.map_to_pixel(*bundle.geo_to_map(lat, lon))
        assert mask[np.round(v).astype(int), np.round(u).astype(int)].all()
        count += len(way)
    assert count > 20


def test_osm_without_drivable_road(tmp_path):
    need(SMALL_OSM)
    osm = tmp_path / "paths.osm"
    osm.write_text('<?xml version="1.0"?>\n<osm version="0.6">\n'
                   '<node id="1" lat="48.1355" lon="10.0690" version="1"/>\n'
                   '<node id="2" lat="48.1360" lon="10.0700" version="1"/>\n'
                   '<way id="5" version="1"><nd ref="1"/><nd ref="2"/>'
                   '<tag k="highway" v="footway"/></way>\n</osm>\n')
    _, nodes = osm_ways(SMALL_OSM)
    white_bundle(str(tmp_path / "b"), nodes, 1.0)
    with pytest.raises(roads.RoadsError, match="paths.osm: no drivable road.*footway"):
        roads.rasterize_roads(str(osm), str(tmp_path / "b"))
    with pytest.raises(roads.RoadsError, match="small_area.osm: no drivable road"):
        roads.rasterize_roads(SMALL_OSM, str(tmp_path / "b"), classes=["motorway"])
    assert load_bundle(str(tmp_path / "b")).road is None       # nothing was written


def test_cli_success(vegas_bundle):
    run = subprocess.run([MAPS, "rasterize-roads", GEOJSON, "--bundle", vegas_bundle,
                          "--lane-width", "3.0"], capture_output=True, text=True, timeout=60)
    assert run.returncode == 0, run.stderr
    assert "38 road lines" in run.stdout
    assert "road: road.png" in open(os.path.join(vegas_bundle, "map.yaml")).read()
    assert load_bundle(vegas_bundle).road.any()


@pytest.mark.parametrize("args, fragment", [
    (["nowhere.geojson"], "nowhere.geojson: road file not found"),
    (["bad.geojson"], "bad.geojson: not readable GeoJSON"),
    (["roads.txt"], "roads.txt: unknown road file type"),
    ([GEOJSON, "--lane-width", "0"], "lane width must be in (0, 10]"),
    ([GEOJSON, "--classes", "footway"], "no drivable road (classes footway)"),
])
def test_cli_errors(vegas_bundle, args, fragment):
    folder = os.path.dirname(vegas_bundle)
    open(os.path.join(folder, "bad.geojson"), "w").write("{not json")
    open(os.path.join(folder, "roads.txt"), "w").write("x")
    run = subprocess.run([MAPS, "rasterize-roads"] + args + ["--bundle", vegas_bundle],
                         capture_output=True, text=True, cwd=folder, timeout=60)
    assert run.returncode == 2
    assert run.stderr.startswith("maps: error: ") and fragment in run.stderr, run.stderr
    assert "Traceback" not in run.stderr


def test_cli_bad_bundle(tmp_path):
    need(GEOJSON)
    write_bundle(str(tmp_path), np.zeros((4, 4, 3), np.uint8), 1.0, (0, 0), (36.2, -115.1, 0))
    text = open(tmp_path / "map.yaml").read().replace("resolution: 1.0", "resolution: 0")
    open(tmp_path / "map.yaml", "w").write(text)
    run = subprocess.run([MAPS, "rasterize-roads", GEOJSON, "--bundle", str(tmp_path)],
                         capture_output=True, text=True, timeout=60)
    assert run.returncode == 2 and "Traceback" not in run.stderr
    assert "map.yaml: field 'resolution' must be > 0" in run.stderr


def test_pbf_gives_the_same_mask_as_xml(tmp_path):
    need(SMALL_OSM)
    import osmium
    pbf = str(tmp_path / "small_area.osm.pbf")
    writer = osmium.SimpleWriter(pbf)

    class Copy(osmium.SimpleHandler):
        def node(self, n):
            writer.add_node(n)

        def way(self, w):
            writer.add_way(w)

    Copy().apply_file(SMALL_OSM)
    writer.close()
    _, nodes = osm_ways(SMALL_OSM)
    white_bundle(str(tmp_path / "b"), nodes, 0.5)
    from_xml, _ = roads.rasterize_roads(SMALL_OSM, str(tmp_path / "b"), write=False)
    from_pbf, _ = roads.rasterize_roads(pbf, str(tmp_path / "b"), write=False)
    assert from_xml.sum() > 1000 and np.array_equal(from_xml, from_pbf)


def test_geojson_multilinestring_with_osm_tags(tmp_path):
    # Two parallel east-west lines 40 m apart about the origin, one 8 m wide by its width
    # tag, one with 3 lanes (10.5 m); a footway in between is not drawn.
    lat0, lon0 = 48.1357, 10.0695
    lc = LocalCartesian(lat0, lon0)
    def line(y):
        lat, lon, _ = lc.reverse(np.array([-50.0, 50.0]), np.array([y, y]))
        return np.column_stack([lon, lat]).tolist()
    doc = {"type": "FeatureCollection", "features": [
        {"type": "Feature", "properties": {"highway": "primary", "width": "8 m", "lanes": "4"},
         "geometry": {"type": "MultiLineString", "coordinates": [line(20.0), line(-20.0)]}},
        {"type": "Feature", "properties": {"highway": "footway"},
         "geometry": {"type": "LineString", "coordinates": line(0.0)}},
        {"type": "Feature", "properties": {"highway": "residential", "lanes": 3},
         "geometry": {"type": "LineString", "coordinates": line(40.0)}},
        {"type": "Feature", "properties": {}, "geometry": {"type": "Point",
                                                           "coordinates": [lon0, lat0]}}]}
    path = tmp_path / "roads.geojson"
    path.write_text(json.dumps(doc))
    res = 0.5
    write_bundle(str(tmp_path / "b"), np.full((200, 160, 3), 255, np.uint8), res, (-40.0, -50.0),
                 (lat0, lon0, 0.0))
    mask, summary = roads.rasterize_roads(str(path), str(tmp_path / "b"))
    assert summary["lines"] == 3 and summary["skipped"] == 1
    bundle = load_bundle(str(tmp_path / "b"))
    column = mask[:, 80]                                   # x = 0.25 m
    _, y = bundle.pixel_to_map(80, np.nonzero(column)[0])
    widths = {c: np.sum(np.abs(y - c) < 8) * res for c in (20.0, -20.0, 40.0)}
    assert widths[20.0] == pytest.approx(8.0, abs=res) and widths[-20.0] == pytest.approx(8.0, abs=res)
    assert widths[40.0] == pytest.approx(10.5, abs=res)
    assert not mask[bundle.map_to_pixel(0.0, 0.0)[1].round().astype(int), 80]   # the footway
