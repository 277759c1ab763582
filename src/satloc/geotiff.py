"""Resampling of georeferenced rasters (GeoTIFF in lat/lon or a projected CRS) onto the map grid.

The map frame is the ENU tangent plane about ``geo_origin``. For points on the WGS84
ellipsoid, PROJ's ellipsoidal orthographic projection centred on the origin gives
exactly LocalCartesian's east/north, so GDAL's warper can resample straight onto the
map grid. The recipe below is shared, step for step, with the C++ loader:

1. target SRS ``+proj=ortho +lat_0=<lat0> +lon_0=<lon0> +x_0=0 +y_0=0 +ellps=WGS84
   +units=m +no_defs`` (lat0/lon0 written with repr, i.e. 17 significant digits);
2. 21 points along each edge of the source footprint (pixel edges 0..W, 0..H, not
   centres) go through the source geotransform and on to that SRS; their min/max,
   snapped outward to multiples of the resolution, are the output bounds;
3. ``gdal.Warp`` to those bounds and the size round((max - min) / resolution), i.e.
   square pixels of the resolution, with bilinear resampling (nearest for a road mask
   put onto an existing grid) and an output alpha band (unknown = outside the source
   or under its alpha/nodata);
4. ``origin = [xmin, ymin, 0]``; ``geo_origin`` defaults to the footprint's centre
   (the geotransform applied to (W/2, H/2)), at height 0.
"""
import dataclasses
import math

import numpy as np
from osgeo import gdal, osr

from satloc.mapbundle import (BundleError, DEFAULT_MAX_SIDE, is_georeferenced, open_raster,
                              raster_to_rgb)

gdal.UseExceptions()
osr.UseExceptions()

ORTHO_PROJ4 = "+proj=ortho +lat_0=%r +lon_0=%r +x_0=0 +y_0=0 +ellps=WGS84 +units=m +no_defs"
EDGE_POINTS = 21


@dataclasses.dataclass
class WarpResult:
    """A raster resampled onto the ENU grid, row 0 at the north edge."""
    rgb: np.ndarray          # HxWx3 uint8
    valid: np.ndarray        # HxW bool
    origin: tuple            # (xmin, ymin): lower-left corner in the map frame (m)
    geo_origin: tuple        # (lat, lon, alt) of the map frame's origin
    resolution: float
    geotransform: tuple      # GDAL geotransform of the warped grid, in the ortho SRS
    srs_wkt: str             # the ortho SRS as WKT


def ortho_srs(lat0, lon0):
    """The ENU plane about (lat0, lon0) as a GDAL spatial reference, x = east, y = north."""
    srs = osr.SpatialReference()
    srs.ImportFromProj4(ORTHO_PROJ4 % (float(lat0), float(lon0)))
    srs.SetAxisMappingStrategy(osr.OAMS_TRADITIONAL_GIS_ORDER)
    return srs


def wgs84_srs():
    """EPSG:4326 with (lon, lat) axis order."""
    srs = osr.SpatialReference()
    srs.ImportFromEPSG(4326)
    srs.SetAxisMappingStrategy(osr.OAMS_TRADITIONAL_GIS_ORDER)
    return srs


def _source_srs(ds):
    srs = ds.GetSpatialRef().Clone()
    srs.SetAxisMappingStrategy(osr.OAMS_TRADITIONAL_GIS_ORDER)
    return srs


def _apply_geotransform(gt, px, py):
    return gt[0] + px * gt[1] + py * gt[2], gt[3] + px * gt[4] + py * gt[5]


def footprint_centre(ds):
    """(lat, lon) of the source footprint's centre: the geotransform at (W/2, H/2)."""
    x, y = _apply_geotransform(ds.GetGeoTransform(), ds.RasterXSize / 2.0, ds.RasterYSize / 2.0)
    to_geo = osr.CoordinateTransformation(_source_srs(ds), wgs84_srs())
    lon, lat, _ = to_geo.TransformPoint(x, y)
    return lat, lon


def footprint_bounds(ds, dst_srs, resolution):
    """Output bounds (xmin, ymin, xmax, ymax) in ``dst_srs``, snapped outward to the resolution."""
    w, h = ds.RasterXSize, ds.RasterYSize
    t = np.linspace(0.0, 1.0, EDGE_POINTS)
    px = np.concatenate([t * w, t * w, np.zeros_like(t), np.full_like(t, w)])
    py = np.concatenate([np.zeros_like(t), np.full_like(t, h), t * h, t * h])
    sx, sy = _apply_geotransform(ds.GetGeoTransform(), px, py)
    to_map = osr.CoordinateTransformation(_source_srs(ds), dst_srs)
    pts = np.array(to_map.TransformPoints(np.column_stack([sx, sy]).tolist()))
    if not np.all(np.isfinite(pts[:, :2])):
        raise ValueError("the footprint does not project onto the tangent plane")
    xs, ys = pts[:, 0], pts[:, 1]
    return (math.floor(xs.min() / resolution) * resolution,
            math.floor(ys.min() / resolution) * resolution,
            math.ceil(xs.max() / resolution) * resolution,
            math.ceil(ys.max() / resolution) * resolution)


def warp_to_enu(ds, path, field, resolution, geo_origin, max_side=DEFAULT_MAX_SIDE,
                bounds=None, resample="bilinear"):
    """Resample a georeferenced dataset onto the ENU grid about ``geo_origin``.

    ``bounds`` (xmin, ymin, xmax, ymax) forces the grid (a road layer onto the
    satellite's); otherwise the footprint rule of the module docstring applies.
    """
    if not is_georeferenced(ds):
        raise BundleError("%s: %s image has no georeference (geotransform and CRS)" % (path, field))
    lat0, lon0 = geo_origin[0], geo_origin[1]
    dst = ortho_srs(lat0, lon0)
    try:
        if bounds is None:
            bounds = footprint_bounds(ds, dst, resolution)
    except (RuntimeError, ValueError) as e:
        raise BundleError("%s: %s footprint cannot be mapped about geo_origin %r (%s)"
                          % (path, field, tuple(geo_origin), e))
    width = int(round((bounds[2] - bounds[0]) / resolution))
    height = int(round((bounds[3] - bounds[1]) / resolution))
    if width > max_side or height > max_side:
        raise BundleError("%s: %s resampled at %g m/px would be %dx%d px, over the limit of %d px"
                          " a side" % (path, field, resolution, width, height, max_side))
    if width < 1 or height < 1:
        raise BundleError("%s: %s footprint is empty at %g m/px" % (path, field, resolution))
    try:
        # The size is given rather than the resolution so that no rounding can add a pixel.
        out = gdal.Warp("", ds, format="MEM", dstSRS=dst.ExportToWkt(), outputBounds=bounds,
                        width=width, height=height, resampleAlg=resample, dstAlpha=True)
    except RuntimeError as e:
        raise BundleError("%s: %s cannot be resampled onto the map grid (%s)" % (path, field, e))
    if out is None or (out.RasterXSize, out.RasterYSize) != (width, height):
        raise BundleError("%s: %s resampling gave an unexpected grid" % (path, field))
    rgb, valid = raster_to_rgb(out, path, field)
    return WarpResult(rgb=rgb, valid=valid, origin=(bounds[0], bounds[1]),
                      geo_origin=(float(lat0), float(lon0), float(geo_origin[2]) if
                                  len(geo_origin) > 2 else 0.0),
                      resolution=float(resolution), geotransform=tuple(out.GetGeoTransform()),
                      srs_wkt=dst.ExportToWkt())


def import_geotiff(path, resolution, geo_origin=None, max_side=DEFAULT_MAX_SIDE):
    """Read a georeferenced raster and resample it onto a new map grid.

    The source may be larger than ``max_side`` (the warper reads it in blocks); the
    limit applies to the resampled grid. ``geo_origin`` (lat, lon[, alt]) defaults to
    the footprint's centre.
    """
    if not (isinstance(resolution, (int, float)) and math.isfinite(resolution)
            and resolution > 0):
        raise BundleError("%s: resolution must be > 0 metres per pixel, got %r" % (path, resolution))
    ds = open_raster(path, "input", max_side=float("inf"))
    if not is_georeferenced(ds):
        raise BundleError("%s: input has no georeference (geotransform and CRS); "
                          "import-geotiff needs a GeoTIFF in lat/lon or a projected CRS" % path)
    if geo_origin is None:
        try:
            geo_origin = footprint_centre(ds) + (0.0,)
        except RuntimeError as e:
            raise BundleError("%s: input CRS cannot be converted to WGS84 (%s)" % (path, e))
    else:
        lat, lon = geo_origin[0], geo_origin[1]
        if not (abs(lat) <= 90 and abs(lon) <= 180):
            raise BundleError("%s: geo_origin %r out of range" % (path, tuple(geo_origin)))
        geo_origin = (float(lat), float(lon), float(geo_origin[2]) if len(geo_origin) > 2 else 0.0)
    return warp_to_enu(ds, path, "input", resolution, geo_origin, max_side)
