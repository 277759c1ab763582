"""Road masks from vector road maps (OSM XML / PBF / bz2 through pyosmium, or GeoJSON).

Each drivable road centre-line is drawn onto the bundle's grid with its real width:
the ``width`` tag (metres) if present, else ``lanes`` x lane width, else a default
for the highway class. The result is a binary mask (no anti-aliasing).
"""
import dataclasses
import json
import math
import os
import re

import numpy as np

from satloc.mapbundle import load_bundle, write_road

DEFAULT_LANE_WIDTH = 3.5
#: OSM highway classes that a car drives on (footways, tracks, cycleways... are not).
DRIVABLE_CLASSES = ("motorway", "trunk", "primary", "secondary", "tertiary", "unclassified",
                    "residential", "service", "living_street", "motorway_link", "trunk_link",
                    "primary_link", "secondary_link", "tertiary_link", "road")
#: Default (lane count, lane width in m or None for --lane-width) when a way has no
#: width or lanes tag. Residential-type streets have narrower lanes.
CLASS_DEFAULTS = {
    "motorway": (4, None), "trunk": (4, None), "primary": (2, None), "secondary": (2, None),
    "tertiary": (2, None), "unclassified": (2, 3.0), "residential": (2, 3.0),
    "living_street": (2, 3.0), "service": (1, None), "road": (2, None),
}
#: SpaceNet road centre-line labels: road_type codes -> OSM classes; lane_number is
#: the total number of lanes.
SPACENET_ROAD_TYPES = {"1": "motorway", "2": "primary", "3": "secondary", "4": "tertiary",
                       "5": "residential", "6": "unclassified", "7": "track"}
_WIDTH_RE = re.compile(r"^\s*([0-9]+(?:[.,][0-9]+)?)\s*(m|metres?|meters?|ft|feet|')?\s*$")


class RoadsError(Exception):
    """A road file is unreadable or holds no usable road."""


@dataclasses.dataclass
class RoadLine:
    """One drivable centre-line: WGS84 vertices and the road's full width."""
    highway: str
    width: float          # metres, kerb to kerb
    lon: np.ndarray
    lat: np.ndarray


def parse_width(value):
    """An OSM ``width`` value in metres ("7", "7.5 m", "3,5", "24 ft"), or None."""
    if value is None:
        return None
    if isinstance(value, (int, float)) and not isinstance(value, bool):
        w = float(value)
    else:
        m = _WIDTH_RE.match(str(value))
        if not m:
            return None
        w = float(m.group(1).replace(",", "."))
        if m.group(2) in ("ft", "feet", "'"):
            w *= 0.3048
    return w if 0.5 <= w <= 100.0 else None


def parse_lanes(value):
    """An OSM ``lanes`` value ("2", "2;3" -> the largest), or None."""
    if value is None:
        return None
    try:
        counts = [int(float(p)) for p in str(value).split(";") if p.strip()]
    except (ValueError, OverflowError):  # OverflowError: "inf" lanes
        return None
    n = max(counts) if counts else 0
    return n if 1 <= n <= 20 else None


def road_width(highway, tags, lane_width=DEFAULT_LANE_WIDTH):
    """Full road width (m) from the width tag, else lanes x lane_width, else the class default."""
    w = parse_width(tags.get("width"))
    if w is not None:
        return w
    lanes = parse_lanes(tags.get("lanes"))
    if lanes is not None:
        return lanes * lane_width
    base = highway[:-5] if highway.endswith("_link") else highway
    n, lw = CLASS_DEFAULTS.get(base, (2, None))
    if highway.endswith("_link"):
        n = 1
    return n * (lw if lw is not None else lane_width)


# ---------------------------------------------------------------- readers
def _geojson_tags(props):
    """OSM-style (highway, tags) from a GeoJSON feature's properties (OSM or SpaceNet)."""
    props = props or {}
    if "highway" in props:
        return str(props["highway"]), props
    if "road_type" in props:
        highway = SPACENET_ROAD_TYPES.get(str(props["road_type"]), "road")
        return highway, {"lanes": props.get("lane_number"), "width": props.get("width")}
    return "road", props


def _member(obj, key, path, where):
    """obj[key] of a JSON object that may be null (None then); an error naming `where` if obj
    is another type (a list, a number ...)."""
    if obj is None:
        return None
    if not isinstance(obj, dict):
        raise RoadsError("%s: %s must be a JSON object, got %s" % (path, where, type(obj).__name__))
    return obj.get(key)


def read_geojson(path, lane_width):
    """RoadLines of every LineString / MultiLineString feature (lon/lat, RFC 7946)."""
    try:
        with open(path, "r", encoding="utf-8") as f:
            doc = json.load(f)
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as e:
        raise RoadsError("%s: not readable GeoJSON (%s)" % (path, e))
    if not isinstance(doc, dict) or not isinstance(doc.get("features"), list):
        raise RoadsError("%s: expected a GeoJSON FeatureCollection with 'features'" % path)
    crs = _member(_member(doc, "crs", path, "field 'crs'"), "properties", path, "field 'crs'")
    crs = str(_member(crs, "name", path, "field 'crs'") or "CRS84")
    if not (crs.endswith("CRS84") or crs.endswith("4326")):
        raise RoadsError("%s: field 'crs' is %s; only WGS84 lon/lat GeoJSON is supported" % (path, crs))
    lines = []
    for i, feat in enumerate(doc["features"]):
        where = "feature %d" % i
        geom = _member(feat, "geometry", path, where)
        kind = _member(geom, "type", path, where + "'s geometry")
        coords = _member(geom, "coordinates", path, where + "'s geometry")
        if kind == "LineString":
            parts = [coords]
        elif kind == "MultiLineString" and isinstance(coords, list):
            parts = coords
        elif kind == "MultiLineString":
            raise RoadsError("%s: %s: a MultiLineString needs a list of lines" % (path, where))
        else:
            continue
        props = _member(feat, "properties", path, where)
        if props is not None and not isinstance(props, dict):
            raise RoadsError("%s: %s: 'properties' must be an object" % (path, where))
        highway, tags = _geojson_tags(props)
        width = road_width(highway, tags, lane_width)
        for part in parts:
            try:
                arr = np.asarray(part, dtype=float)
            except (TypeError, ValueError):
                raise RoadsError("%s: feature %d has malformed coordinates" % (path, i))
            if arr.ndim != 2 or arr.shape[0] < 2 or arr.shape[1] < 2:
                raise RoadsError("%s: feature %d: a line needs >= 2 [lon, lat] points" % (path, i))
            lines.append(RoadLine(highway, width, arr[:, 0], arr[:, 1]))
    return lines


def read_osm(path, lane_width):
    """RoadLines of every highway way of an OSM file (XML, PBF or bz2; pyosmium)."""
    import osmium

    class Ways(osmium.SimpleHandler):
        def __init__(self):
            super().__init__()
            self.lines = []

        def way(self, w):
            highway = w.tags.get("highway")
            if highway is None:
                return
            tags = {k: w.tags.get(k) for k in ("width", "lanes")}
            width = road_width(highway, tags, lane_width)
            run = []
            # A way cut by the extract's border has nodes without location: split there.
            # A lone located node is kept: drawn as a disc of the road's width.
            for n in list(w.nodes) + [None]:
                if n is not None and n.location.valid():
                    run.append((n.location.lon, n.location.lat))
                    continue
                if run:
                    arr = np.asarray(run)
                    self.lines.append(RoadLine(highway, width, arr[:, 0], arr[:, 1]))
                run = []

    handler = Ways()
    try:
        handler.apply_file(path, locations=True)
    except (RuntimeError, ValueError, osmium.InvalidLocationError) as e:  # osmium's parse errors
        raise RoadsError("%s: not a readable OSM file (%s)" % (path, e))
    return handler.lines


def read_roads(path, lane_width=DEFAULT_LANE_WIDTH):
    """All road lines of a vector file, chosen by its extension."""
    if not os.path.isfile(path):
        raise RoadsError("%s: road file not found" % path)
    name = path.lower()
    if name.endswith((".geojson", ".json")):
        return read_geojson(path, lane_width)
    if name.endswith((".osm", ".osm.pbf", ".pbf", ".osm.bz2", ".osm.gz", ".osc")):
        return read_osm(path, lane_width)
    raise RoadsError("%s: unknown road file type; expected .osm, .osm.pbf, .osm.bz2 or .geojson"
                     % path)


# ---------------------------------------------------------------- rasterizing
def _draw_capsule(mask, p, q, radius):
    """Mark the pixels whose centre lies within ``radius`` px of segment p-q.

    Written out instead of cv2.line/fillPoly: OpenCV's thick lines and polygon fills
    cover about one pixel more than the requested width (measured: thickness 14 ->
    15 px, 15 -> 17 px), a bias the road width would inherit. The exact distance to
    the segment keeps the mask within a pixel of the true width at any angle.
    """
    h, w = mask.shape
    x0 = max(0, int(math.floor(min(p[0], q[0]) - radius)))
    x1 = min(w - 1, int(math.ceil(max(p[0], q[0]) + radius)))
    y0 = max(0, int(math.floor(min(p[1], q[1]) - radius)))
    y1 = min(h - 1, int(math.ceil(max(p[1], q[1]) + radius)))
    if x0 > x1 or y0 > y1:
        return
    xs = np.arange(x0, x1 + 1, dtype=float)[None, :] - p[0]
    ys = np.arange(y0, y1 + 1, dtype=float)[:, None] - p[1]
    dx, dy = q[0] - p[0], q[1] - p[1]
    length2 = dx * dx + dy * dy
    t = np.clip((xs * dx + ys * dy) / length2, 0.0, 1.0) if length2 > 0 else 0.0
    dist2 = (xs - t * dx) ** 2 + (ys - t * dy) ** 2
    mask[y0:y1 + 1, x0:x1 + 1] |= dist2 <= radius * radius


def rasterize_lines(bundle, lines):
    """Binary road mask (HxW bool, True = road) of ``lines`` on the bundle's grid."""
    mask = np.zeros((bundle.height, bundle.width), dtype=bool)
    for line in lines:
        x, y = bundle.geo_to_map(line.lat, line.lon)
        u, v = bundle.map_to_pixel(x, y)
        radius = 0.5 * line.width / bundle.resolution
        # Long segments are cut into pieces so that each piece's bounding box stays small.
        step = max(32.0, 2.0 * radius)
        if len(u) == 1:
            _draw_capsule(mask, (u[0], v[0]), (u[0], v[0]), radius)
        for i in range(len(u) - 1):
            p, q = np.array([u[i], v[i]]), np.array([u[i + 1], v[i + 1]])
            pieces = max(1, int(math.ceil(np.hypot(*(q - p)) / step)))
            for k in range(pieces):
                _draw_capsule(mask, p + (q - p) * (k / pieces), p + (q - p) * ((k + 1) / pieces),
                              radius)
    return mask


def rasterize_roads(road_file, bundle_path, lane_width=DEFAULT_LANE_WIDTH,
                    classes=DRIVABLE_CLASSES, write=True):
    """Rasterize a road file into a bundle's road mask; writes BUNDLE/road.png and map.yaml.

    Returns (mask, summary dict). Raises RoadsError when no drivable road is found in
    the file or none falls inside the bundle, BundleError for a bad bundle.
    """
    if not (isinstance(lane_width, (int, float)) and 0 < lane_width <= 10):
        raise RoadsError("lane width must be in (0, 10] m, got %r" % (lane_width,))
    bundle = load_bundle(bundle_path)
    lines = read_roads(road_file, lane_width)
    classes = set(classes)
    drivable = [ln for ln in lines if ln.highway in classes]
    if not drivable:
        found = sorted({ln.highway for ln in lines})
        raise RoadsError("%s: no drivable road (classes %s); found highway classes: %s"
                         % (road_file, ",".join(sorted(classes)), ",".join(found) or "none"))
    mask = rasterize_lines(bundle, drivable)
    if not mask.any():
        raise RoadsError("%s: none of its %d drivable roads falls inside the bundle %s"
                         % (road_file, len(drivable), bundle.folder))
    if write:
        write_road(bundle.folder, mask)
    summary = dict(lines=len(drivable), skipped=len(lines) - len(drivable),
                   road_pct=100.0 * mask.mean(), width=bundle.width, height=bundle.height)
    return mask, summary
