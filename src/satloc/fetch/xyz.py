"""XYZ / WMTS-style tile servers: ``{z}/{x}/{y}`` templates on the Web Mercator grid.

The tiles of the box are assembled into one EPSG:3857 raster (a GDAL MEM dataset
with an alpha band: 0 where a tile was missing), which :func:`satloc.geotiff.warp_to_enu`
resamples onto the bundle's ENU grid, exactly as a georeferenced GeoTIFF would be.
"""
import dataclasses

import numpy as np
from osgeo import gdal, osr

from satloc import geotiff
from satloc.fetch import mercator
from satloc.fetch.area import enu_bounds
from satloc.fetch.client import FetchError, TileMissing, redact
from satloc.mapbundle import road_from_rgb

gdal.UseExceptions()


@dataclasses.dataclass
class FetchResult:
    rgb: np.ndarray
    valid: np.ndarray
    road: np.ndarray          # HxW bool or None
    origin: tuple
    geo_origin: tuple
    resolution: float
    info: dict                # what was fetched, for the summary and fetch.yaml


def format_template(template, z, x, y, subdomains="abc", key=None):
    """Fill {z} {x} {y} (and {s}, {key}) by plain replacement: no format-string evaluation."""
    url = template.replace("{z}", str(z)).replace("{x}", str(x)).replace("{y}", str(y))
    if "{s}" in url:
        url = url.replace("{s}", subdomains[(x + y) % len(subdomains)])
    if "{key}" in url:
        if not key:
            raise FetchError("%s: the template has {key} but no key was given (set "
                             "SATLOC_MAPS_KEY or --key-file)" % template)
        url = url.replace("{key}", key)
    return url


def check_template(template):
    for field in ("{z}", "{x}", "{y}"):
        if field not in template:
            raise FetchError("--url %s: the template needs {z}, {x} and {y} (missing %s)"
                             % (redact(template), field))


def tile_range(area, zoom, tile):
    """Inclusive tile indices (x0, y0, x1, y1) that cover the box."""
    xw, yn = mercator.latlon_to_world(area.lat1, area.lon0, zoom, tile)
    xe, ys = mercator.latlon_to_world(area.lat0, area.lon1, zoom, tile)
    last = 2 ** zoom - 1
    x0, y0 = int(np.clip(xw // tile, 0, last)), int(np.clip(yn // tile, 0, last))
    x1 = int(np.clip(np.ceil(xe / tile) - 1, x0, last))
    y1 = int(np.clip(np.ceil(ys / tile) - 1, y0, last))
    return x0, y0, x1, y1


def epsg3857_dataset(width, height, left_px, top_px, world_px, rgb=None, valid=None):
    """A MEM dataset (RGB + alpha) whose pixel edges are world pixels of a ``world_px`` world.

    ``left_px``, ``top_px``: world-pixel position of the raster's north-west corner.
    """
    ds = gdal.GetDriverByName("MEM").Create("", width, height, 4, gdal.GDT_Byte)
    m_per_px = 2.0 * mercator.HALF_WORLD_M / world_px
    ds.SetGeoTransform((left_px * m_per_px - mercator.HALF_WORLD_M, m_per_px, 0.0,
                        mercator.HALF_WORLD_M - top_px * m_per_px, 0.0, -m_per_px))
    srs = osr.SpatialReference()
    srs.ImportFromEPSG(3857)
    ds.SetSpatialRef(srs)
    ds.GetRasterBand(4).SetColorInterpretation(gdal.GCI_AlphaBand)
    if rgb is not None:
        for b in range(3):
            ds.GetRasterBand(b + 1).WriteArray(rgb[..., b])
        ds.GetRasterBand(4).WriteArray(np.where(valid, 255, 0).astype(np.uint8))
    return ds


def _mosaic(template, zoom, rng, tile, client, key, missing, bar, subdomains):
    """One EPSG:3857 MEM dataset (RGB + alpha) from the tiles in ``rng``."""
    x0, y0, x1, y1 = rng
    w, h = (x1 - x0 + 1) * tile, (y1 - y0 + 1) * tile
    ds = epsg3857_dataset(w, h, x0 * tile, y0 * tile, mercator.world_size(zoom, tile))
    missing_tiles = 0
    for ty in range(y0, y1 + 1):
        for tx in range(x0, x1 + 1):
            url = format_template(template, zoom, tx, ty, subdomains, key)
            try:
                rgb, valid = client.get_image(url, (tile, tile))
            except TileMissing as e:
                if missing == "fail":
                    raise FetchError("%s; pass --missing unknown to leave missing tiles "
                                     "as unknown pixels" % e)
                missing_tiles += 1
                bar.update(1)
                continue
            ox, oy = (tx - x0) * tile, (ty - y0) * tile
            for b in range(3):
                ds.GetRasterBand(b + 1).WriteArray(rgb[..., b], ox, oy)
            ds.GetRasterBand(4).WriteArray(np.where(valid, 255, 0).astype(np.uint8), ox, oy)
            bar.update(1)
    return ds, missing_tiles


def fetch_xyz(area, zoom, resolution, template, client, bar, road_template=None, key=None,
              missing="fail", max_tiles=10000, tile=256, subdomains="abc"):
    """Fetch the box's tiles (and road tiles) and resample them onto the ENU grid."""
    check_template(template)
    if road_template:
        check_template(road_template)
    rng = tile_range(area, zoom, tile)
    n = (rng[2] - rng[0] + 1) * (rng[3] - rng[1] + 1)
    total = n * (2 if road_template else 1)
    if total > max_tiles:
        raise FetchError("the box needs %d tiles at zoom %d, over the limit of %d (--max-tiles);"
                         " use a smaller box or zoom" % (total, zoom, max_tiles))
    geo_origin = area.centre + (0.0,)
    if resolution is None:
        resolution = float("%.4g" % mercator.ground_resolution(area.centre[0], zoom, tile))
    bounds = enu_bounds(area, geo_origin, resolution)
    bar.reset(total=total)
    ds, missed = _mosaic(template, zoom, rng, tile, client, key, missing, bar, subdomains)
    sat = geotiff.warp_to_enu(ds, redact(template), "satellite", resolution, geo_origin,
                              bounds=bounds)
    road = None
    if road_template:
        rds, missed_road = _mosaic(road_template, zoom, rng, tile, client, key, missing, bar,
                                   subdomains)
        missed += missed_road
        warped = geotiff.warp_to_enu(rds, redact(road_template), "road", resolution, geo_origin,
                                     bounds=bounds)
        road = road_from_rgb(warped.rgb) & warped.valid
    info = {"source": "xyz", "url": redact(template), "zoom": zoom, "tiles": total,
            "missing_tiles": missed}
    if road_template:
        info["road_url"] = redact(road_template)
    return FetchResult(rgb=sat.rgb, valid=sat.valid, road=road, origin=sat.origin,
                       geo_origin=geo_origin, resolution=resolution, info=info)
