"""Map bundles (DESIGN §4): a folder with map.yaml, a satellite image and a road mask.

Pixel convention, shared with the C++ loader so that both agree to the pixel:
continuous image coordinates (u, v) put the centre of column c, row r at (c, r), row 0
at the TOP of the image; ``origin`` is the map position of the lower-left CORNER of the
lower-left pixel (ROS map_server). The map frame is the ENU plane about ``geo_origin``.
"""
import dataclasses
import math
import os
import tempfile
import warnings

import cv2
import numpy as np
import yaml
from osgeo import gdal

from satloc.geo import LocalCartesian

gdal.UseExceptions()

DEFAULT_MAX_SIDE = 20000
KNOWN_KEYS = ("satellite", "road", "road_negate", "resolution", "origin", "geo_origin")


class BundleError(Exception):
    """A map bundle (or an image in it) is missing, malformed or inconsistent."""


@dataclasses.dataclass
class MapBundle:
    """A loaded map bundle. Images are row 0 at the top (north)."""
    folder: str
    satellite: np.ndarray            # HxWx3 uint8, RGB
    satellite_valid: np.ndarray      # HxW bool, False where the image has no data
    road: np.ndarray                 # HxW bool (True = road), or None without a road layer
    resolution: float                # metres per pixel
    origin: tuple                    # (x0, y0): map position of the lower-left pixel's corner
    geo_origin: tuple                # (lat, lon, alt) of the map-frame origin, WGS84
    width: int
    height: int

    def pixel_to_map(self, u, v):
        """Continuous pixel coordinates (u right, v down, centres at integers) to map (x, y)."""
        u = np.asarray(u, dtype=float)
        v = np.asarray(v, dtype=float)
        x = self.origin[0] + (u + 0.5) * self.resolution
        y = self.origin[1] + (self.height - v - 0.5) * self.resolution
        return x, y

    def map_to_pixel(self, x, y):
        """Map (x east, y north) in metres to continuous pixel coordinates (u, v)."""
        x = np.asarray(x, dtype=float)
        y = np.asarray(y, dtype=float)
        u = (x - self.origin[0]) / self.resolution - 0.5
        v = self.height - 0.5 - (y - self.origin[1]) / self.resolution
        return u, v

    def local_cartesian(self):
        return LocalCartesian(*self.geo_origin)

    def geo_to_map(self, lat, lon, alt=0.0):
        """WGS84 (deg) to map (x, y); the point is on the ellipsoid unless ``alt`` is given.

        Height 0 matches the GeoTIFF resampling (PROJ's ortho maps ellipsoid points)
        and the C++ GeoPoint's default. A height h moves (x, y) by about h * d / 6371 km
        at distance d from the origin (1.6 cm for h = 100 m, d = 1 km).
        """
        x, y, _ = self.local_cartesian().forward(lat, lon, alt)
        return x, y

    def map_to_geo(self, x, y, alt=0.0):
        """Map (x, y) to WGS84 (lat, lon) of the point at height ``alt`` (default: on the ellipsoid).

        Inverse of :meth:`geo_to_map`: the up coordinate z is solved so that the
        point lies at that height; it converges in a few steps because the local up
        direction is nearly parallel to the origin's within any map.
        """
        lc = self.local_cartesian()
        x = np.asarray(x, dtype=float)
        y = np.asarray(y, dtype=float)
        z = np.zeros(np.broadcast(x, y).shape)
        for _ in range(4):
            lat, lon, h = lc.reverse(x, y, z)
            z = z - (h - alt)
        return lat, lon


# ---------------------------------------------------------------- raster reading
IMAGE_DRIVERS = ['PNG', 'JPEG', 'GTiff']


def open_raster(path, field, max_side=DEFAULT_MAX_SIDE):
    """Open an image with GDAL and check its size from the header before any pixel is read."""
    if not os.path.isfile(path):
        raise BundleError("%s: %s image not found" % (path, field))
    try:
        # The bundle's formats only (DESIGN §4): a VRT or another GDAL "image" could read
        # other files of the machine or reach out to the network.
        ds = gdal.OpenEx(path, gdal.OF_RASTER | gdal.OF_READONLY, allowed_drivers=IMAGE_DRIVERS)
    except RuntimeError as e:
        raise BundleError("%s: %s image is corrupt or not a PNG, JPEG or GeoTIFF image (%s)" % (path, field, e))
    if ds is None:
        raise BundleError("%s: %s image cannot be opened as PNG, JPEG or GeoTIFF" % (path, field))
    if ds.RasterXSize > max_side or ds.RasterYSize > max_side:
        raise BundleError("%s: %s image is %dx%d px, over the limit of %d px a side"
                          % (path, field, ds.RasterXSize, ds.RasterYSize, max_side))
    return ds


def is_georeferenced(ds):
    """True when the dataset has both a geotransform and a coordinate system."""
    try:
        return ds.GetGeoTransform(can_return_null=True) is not None and ds.GetSpatialRef() is not None
    except RuntimeError as e:   # GDAL reads the georeference tags only now (e.g. a corrupt TIFF key)
        raise BundleError("%s: the image has a corrupt georeference (%s)" % (ds.GetDescription(), e))


def raster_to_rgb(ds, path, field):
    """Decode a GDAL dataset into (HxWx3 uint8 RGB, HxW bool validity).

    1 band = grey (replicated, or expanded through its palette), 2 = grey + alpha,
    3 = RGB, 4 = RGBA. 16-bit data is scaled to 8 bit by /257 (rounded). The alpha
    band is the one GDAL calls alpha, else the last of 2 or 4 bands; without alpha,
    band 1's GDAL mask (nodata) gives the validity. Same rule as the C++ loader.
    """
    n = ds.RasterCount
    if n not in (1, 2, 3, 4):
        raise BundleError("%s: %s image has %d bands; expected 1, 2, 3 or 4" % (path, field, n))
    dtypes = {ds.GetRasterBand(i + 1).DataType for i in range(n)}
    if not dtypes <= {gdal.GDT_Byte, gdal.GDT_UInt16}:
        names = sorted(gdal.GetDataTypeName(t) for t in dtypes)
        raise BundleError("%s: %s image has sample type %s; expected 8 or 16 bit unsigned"
                          % (path, field, "/".join(names)))
    alpha = [i for i in range(n) if ds.GetRasterBand(i + 1).GetColorInterpretation()
             == gdal.GCI_AlphaBand]
    alpha = alpha[-1] if alpha else (n - 1 if n in (2, 4) else None)
    first = ds.GetRasterBand(1)
    try:
        data = ds.ReadAsArray()
        mask = None
        if alpha is None and first.GetMaskFlags() != gdal.GMF_ALL_VALID:
            mask = first.GetMaskBand().ReadAsArray() > 0
    except RuntimeError as e:
        raise BundleError("%s: %s image is corrupt or truncated (%s)" % (path, field, e))
    if data is None:
        raise BundleError("%s: %s image has no readable pixels" % (path, field))
    data = data.reshape((n,) + data.shape[-2:])
    if data.dtype == np.uint16:
        data = np.rint(data / 257.0).astype(np.uint8)
    valid = data[alpha] > 0 if alpha is not None else (
        mask if mask is not None else np.ones(data.shape[1:], dtype=bool))
    colour = data[[i for i in range(n) if i != alpha]]
    palette = first.GetColorTable()
    if len(colour) == 1 and palette is not None:
        lut = np.zeros((256, 3), np.uint8)
        for i in range(min(256, palette.GetCount())):
            lut[i] = palette.GetColorEntry(i)[:3]
        rgb = lut[colour[0]]
    elif len(colour) == 1:
        rgb = np.repeat(colour[0][..., None], 3, axis=2)
    else:
        rgb = np.moveaxis(colour[:3], 0, -1)
    return np.ascontiguousarray(rgb), valid


# ---------------------------------------------------------------- map.yaml
def _is_number(v):
    return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)


def _parse_yaml(yaml_path):
    if not os.path.isfile(yaml_path):
        raise BundleError("%s: map.yaml not found" % yaml_path)
    try:
        with open(yaml_path, "r", encoding="utf-8") as f:
            doc = yaml.safe_load(f)
    except OSError as e:
        raise BundleError("%s: cannot read (%s)" % (yaml_path, e))
    except Exception as e:  # noqa: B902
        # Besides YAMLError and UnicodeDecodeError, PyYAML's constructors raise ValueError,
        # IndexError, TypeError ... on a bad explicit tag (!!float "", !!int x): fuzzing found them.
        raise BundleError("%s: not valid YAML (%s: %s)" % (yaml_path, type(e).__name__, e))
    if not isinstance(doc, dict):
        raise BundleError("%s: expected a mapping of keys, got %s" % (yaml_path, type(doc).__name__))
    return doc


def _validate(doc, yaml_path):
    """Check the types and ranges of map.yaml's fields; return them normalised."""
    def bad(field, why):
        return BundleError("%s: field '%s' %s" % (yaml_path, field, why))

    for key in doc:
        if key not in KNOWN_KEYS:
            warnings.warn("%s: unknown key '%s' ignored" % (yaml_path, key))
    # origin and geo_origin may be left out when the satellite image is georeferenced.
    for key in ("satellite", "resolution"):
        if key not in doc:
            raise bad(key, "is missing")
    if not isinstance(doc["satellite"], str) or not doc["satellite"]:
        raise bad("satellite", "must be a file name, got %r" % (doc["satellite"],))
    road = doc.get("road")
    if road is not None and (not isinstance(road, str) or not road):
        raise bad("road", "must be a file name, got %r" % (road,))
    negate = doc.get("road_negate", False)
    if not isinstance(negate, bool):
        raise bad("road_negate", "must be true or false, got %r" % (negate,))
    res = doc["resolution"]
    if not _is_number(res):
        raise bad("resolution", "must be a number (metres per pixel), got %r" % (res,))
    if res <= 0:
        raise bad("resolution", "must be > 0, got %r" % (res,))
    origin = doc.get("origin")
    if origin is not None:
        if (not isinstance(origin, list) or len(origin) not in (2, 3)
                or not all(_is_number(v) for v in origin)):
            raise bad("origin", "must be a list [x0, y0, yaw] of numbers, got %r" % (origin,))
        if len(origin) == 3 and origin[2] != 0:
            raise bad("origin", "yaw must be 0 (rotated maps are not supported), got %r"
                      % origin[2])
        origin = (float(origin[0]), float(origin[1]))
    geo = doc.get("geo_origin")
    if geo is not None:
        if not isinstance(geo, dict) or "lat" not in geo or "lon" not in geo:
            raise bad("geo_origin", "must be a mapping {lat, lon, alt}, got %r" % (geo,))
        for k in ("lat", "lon", "alt"):
            if k in geo and not _is_number(geo[k]):
                raise bad("geo_origin.%s" % k, "must be a number, got %r" % (geo[k],))
        if abs(geo["lat"]) > 90 or abs(geo["lon"]) > 180:
            raise bad("geo_origin", "lat/lon out of range: %r" % (geo,))
        geo = (float(geo["lat"]), float(geo["lon"]), float(geo.get("alt", 0.0)))
    return dict(satellite=doc["satellite"], road=road, road_negate=negate, resolution=float(res),
                origin=origin, geo_origin=geo)


def _yaml_path(path):
    return os.path.join(path, "map.yaml") if os.path.isdir(path) else path


def road_from_rgb(rgb, negate=False):
    """Road mask from a road-map image: grey < 128 is road (>= 128 with negate).

    Grey is OpenCV's RGB2GRAY (ITU-R 601 luma), the same as the C++ loader.
    """
    grey = cv2.cvtColor(rgb, cv2.COLOR_RGB2GRAY)
    return grey >= 128 if negate else grey < 128


# ---------------------------------------------------------------- loading
def _load_satellite(path, fields, yaml_path, max_side):
    """The satellite layer and its grid: (rgb, valid, origin, geo_origin).

    A georeferenced image is resampled onto the ENU grid about ``geo_origin`` (default:
    its footprint's centre), and that grid's corner replaces ``origin``.
    """
    from satloc import geotiff    # imported here: geotiff builds on this module's raster reader
    ds = open_raster(path, "satellite", max_side)
    if is_georeferenced(ds):
        geo_origin = fields["geo_origin"]
        if geo_origin is None:
            try:
                geo_origin = geotiff.footprint_centre(ds) + (0.0,)
            except RuntimeError as e:
                raise BundleError("%s: satellite CRS cannot be converted to WGS84 (%s)" % (path, e))
        warped = geotiff.warp_to_enu(ds, path, "satellite", fields["resolution"], geo_origin,
                                     max_side)
        origin = fields["origin"]
        if origin is not None and math.hypot(warped.origin[0] - origin[0],
                                             warped.origin[1] - origin[1]) > fields["resolution"]:
            warnings.warn("%s: field 'origin' %r ignored: the georeference of %s puts the "
                          "lower-left corner at %r" % (yaml_path, list(origin), path,
                                                       list(warped.origin)))
        return warped.rgb, warped.valid, warped.origin, warped.geo_origin
    for key in ("origin", "geo_origin"):
        if fields[key] is None:
            raise BundleError("%s: field '%s' is missing (needed: %s has no georeference)"
                              % (yaml_path, key, path))
    rgb, valid = raster_to_rgb(ds, path, "satellite")
    return rgb, valid, fields["origin"], fields["geo_origin"]


def _load_road(path, bundle_grid, max_side):
    """The road mask on the satellite's grid; a georeferenced image is resampled onto it."""
    from satloc import geotiff
    origin, width, height, resolution, geo_origin = bundle_grid
    ds = open_raster(path, "road", max_side)
    if is_georeferenced(ds):
        bounds = (origin[0], origin[1], origin[0] + width * resolution,
                  origin[1] + height * resolution)
        rgb = geotiff.warp_to_enu(ds, path, "road", resolution, geo_origin, max_side,
                                  bounds=bounds, resample="near").rgb
    else:
        rgb, _ = raster_to_rgb(ds, path, "road")
    return rgb


def load_bundle(path, max_side=DEFAULT_MAX_SIDE):
    """Load and validate a map bundle; ``path`` is its folder or its map.yaml.

    A satellite or road image that carries a georeference (GeoTIFF in lat/lon or a
    projected CRS) is resampled onto the ENU grid of ``resolution`` and ``geo_origin``
    (see :mod:`satloc.geotiff`); the satellite's footprint then defines ``origin``.
    Raises BundleError naming the file and field on any problem.
    """
    yaml_path = _yaml_path(path)
    fields = _validate(_parse_yaml(yaml_path), yaml_path)
    folder = os.path.dirname(os.path.abspath(yaml_path))
    sat_path = os.path.join(folder, fields["satellite"])
    rgb, valid, origin, geo_origin = _load_satellite(sat_path, fields, yaml_path, max_side)
    height, width = valid.shape
    road = None
    if fields["road"] is not None:
        road_path = os.path.join(folder, fields["road"])
        road_rgb = _load_road(road_path, (origin, width, height, fields["resolution"], geo_origin),
                              max_side)
        if road_rgb.shape[:2] != (height, width):
            raise BundleError("%s: field 'road': %s is %dx%d px but satellite %s is %dx%d px"
                              % (yaml_path, road_path, road_rgb.shape[1], road_rgb.shape[0],
                                 sat_path, width, height))
        road = road_from_rgb(road_rgb, fields["road_negate"])
    return MapBundle(folder=folder, satellite=rgb, satellite_valid=valid, road=road,
                     resolution=fields["resolution"], origin=origin, geo_origin=geo_origin,
                     width=width, height=height)


# ---------------------------------------------------------------- writing
def _umask():
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


def _publish(tmp, path):
    """Give a temporary file ordinary permissions (mkstemp makes it 0600) and rename it over."""
    os.chmod(tmp, 0o666 & ~_umask())
    os.replace(tmp, path)


def _atomic_write_png(path, image):
    """Write a PNG next to its destination, then rename it over (never a half file)."""
    folder = os.path.dirname(path)
    fd, tmp = tempfile.mkstemp(prefix=".tmp-", suffix=".png", dir=folder)
    os.close(fd)
    try:
        if not cv2.imwrite(tmp, image):
            raise BundleError("%s: cannot write the image" % path)
        _publish(tmp, path)
    finally:
        if os.path.exists(tmp):
            os.remove(tmp)


def _num(v):
    """A float as YAML 1.1 reads it back (PyYAML needs a '.' in '1.0e-05')."""
    text = repr(float(v))
    return text.replace("e", ".0e") if "e" in text and "." not in text else text


def _format_yaml(doc):
    """map.yaml text with a commented header; known keys first, in a fixed order."""
    lines = ["# satloc map bundle (DESIGN §4). Images: row 0 = north edge.",
             "satellite: %s" % doc["satellite"]]
    if doc.get("road"):
        lines.append("road: %s                # road pixels dark unless road_negate" % doc["road"])
        lines.append("road_negate: %s" % ("true" if doc.get("road_negate") else "false"))
    lines.append("resolution: %s          # metres per pixel" % _num(doc["resolution"]))
    if doc.get("origin") is not None:      # left out: taken from a georeferenced satellite
        x0, y0 = doc["origin"][:2]
        lines.append("origin: [%s, %s, 0.0]   # map x, y (m) of the lower-left pixel's "
                     "lower-left corner" % (_num(x0), _num(y0)))
    if doc.get("geo_origin") is not None:
        lat, lon, alt = doc["geo_origin"]
        lines.append("geo_origin: {lat: %s, lon: %s, alt: %s}   # WGS84 point of map (0, 0)"
                     % (_num(lat), _num(lon), _num(alt)))
    extra = {k: v for k, v in doc.items() if k not in KNOWN_KEYS}
    text = "\n".join(lines) + "\n"
    if extra:
        text += yaml.safe_dump(extra, default_flow_style=False, sort_keys=True)
    return text


def _atomic_write_text(path, text):
    fd, tmp = tempfile.mkstemp(prefix=".tmp-", suffix=".yaml", dir=os.path.dirname(path))
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as f:
            f.write(text)
        _publish(tmp, path)
    finally:
        if os.path.exists(tmp):
            os.remove(tmp)


def road_to_png(road):
    """Road mask -> PNG pixels: road dark (0) on white (255), as the paper's road maps."""
    return np.where(np.asarray(road, dtype=bool), 0, 255).astype(np.uint8)


def write_bundle(folder, satellite_rgb, resolution, origin, geo_origin, road=None,
                 satellite_valid=None, extra_yaml=None):
    """Write satellite.png (RGBA if some pixels are invalid), road.png and map.yaml.

    Each file is written to a temporary name and renamed, map.yaml last, so a reader
    never sees a half-written bundle. Returns the path of map.yaml.
    """
    rgb = np.asarray(satellite_rgb)
    if rgb.ndim != 3 or rgb.shape[2] != 3 or rgb.dtype != np.uint8:
        raise BundleError("%s: satellite must be HxWx3 uint8, got %s %s"
                          % (folder, rgb.shape, rgb.dtype))
    if not (_is_number(resolution) and resolution > 0):
        raise BundleError("%s: resolution must be > 0, got %r" % (folder, resolution))
    height, width = rgb.shape[:2]
    for name, layer in (("road", road), ("satellite_valid", satellite_valid)):
        if layer is not None and np.shape(layer) != (height, width):
            raise BundleError("%s: %s is %s but satellite is %dx%d" % (folder, name,
                              np.shape(layer), height, width))
    try:
        os.makedirs(folder, exist_ok=True)
    except OSError as e:
        raise BundleError("%s: cannot create the bundle folder (%s)" % (folder, e.strerror))
    bgr = cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR)
    if satellite_valid is not None and not np.all(satellite_valid):
        alpha = np.where(satellite_valid, 255, 0).astype(np.uint8)
        bgr = np.dstack([bgr, alpha])
    _atomic_write_png(os.path.join(folder, "satellite.png"), bgr)
    doc = dict(extra_yaml or {})
    doc.update(satellite="satellite.png", resolution=resolution, origin=tuple(origin),
               geo_origin=tuple(geo_origin) + (0.0,) * (3 - len(geo_origin)))
    if road is not None:
        _atomic_write_png(os.path.join(folder, "road.png"), road_to_png(road))
        doc.update(road="road.png", road_negate=False)
    yaml_path = os.path.join(folder, "map.yaml")
    _atomic_write_text(yaml_path, _format_yaml(doc))
    return yaml_path


def write_road(path, road):
    """Store a road mask in an existing bundle: BUNDLE/road.png, and map.yaml's road key.

    The mask must match the bundle's grid (the caller rasterized on the loaded bundle).
    """
    yaml_path = _yaml_path(path)
    raw = _parse_yaml(yaml_path)
    fields = _validate(raw, yaml_path)
    folder = os.path.dirname(os.path.abspath(yaml_path))
    _atomic_write_png(os.path.join(folder, "road.png"), road_to_png(road))
    doc = {k: v for k, v in raw.items() if k not in KNOWN_KEYS}
    doc.update(satellite=fields["satellite"], road="road.png", road_negate=False,
               resolution=fields["resolution"], origin=fields["origin"],
               geo_origin=fields["geo_origin"])
    _atomic_write_text(yaml_path, _format_yaml(doc))
    return yaml_path
