"""Google Static Maps API patches, as the paper fetched them, stitched into one bundle.

Each request is a 640x640 (times ``scale``) north-up image about a requested centre at
one zoom. The bottom ``crop`` rows (logical pixels; the logo and copyright strip) are
cut off, so a kept patch is 640 x (640 - crop). Patches overlap by ``overlap`` of a
side. The requested centre is the image's middle (pixel edge 320, 320 in logical
pixels), so Web Mercator math gives each kept patch's centre; ``satloc.stitch``
refines the placement with SIFT and a global least-squares solve, and the road-map
patches (the paper's style: every feature off, roads black on white) get the
satellite patches' placement. The mosaic is then resampled onto the ENU grid.
"""
import math
import urllib.parse

import cv2
import numpy as np

from satloc import geotiff, stitch
from satloc.fetch import mercator, xyz
from satloc.fetch.area import enu_bounds
from satloc.fetch.client import FetchError
from satloc.fetch.xyz import FetchResult
from satloc.mapbundle import road_from_rgb

DEFAULT_URL = "https://maps.googleapis.com/maps/api/staticmap"
SIDE = 640
#: The paper's road map: every feature off, road geometry on in black, no labels. Landscape
#: and water are switched back on in white, so that the background is white too (the API
#: has no background-colour parameter; with all features off it shows a light grey).
ROAD_STYLE = (
    "feature:all|element:all|visibility:off",
    "feature:landscape|element:geometry|visibility:on|color:0xffffff",
    "feature:water|element:geometry|visibility:on|color:0xffffff",
    "feature:road|element:geometry|visibility:on|color:0x000000",
    "element:labels|visibility:off",
)


def patch_centres(area, zoom, overlap, crop):
    """Requested and kept centres (world px, logical) of a grid covering the box."""
    xw, yn = mercator.latlon_to_world(area.lat1, area.lon0, zoom)
    xe, ys = mercator.latlon_to_world(area.lat0, area.lon1, zoom)
    kw, kh = float(SIDE), float(SIDE - crop)
    step = (kw * (1.0 - overlap), kh * (1.0 - overlap))
    counts = []
    for span, size, st in ((xe - xw, kw, step[0]), (ys - yn, kh, step[1])):
        counts.append(1 if span <= size else int(math.ceil((span - size) / st)) + 1)
    nx, ny = counts
    left = 0.5 * (xw + xe) - 0.5 * (kw + (nx - 1) * step[0])
    top = 0.5 * (yn + ys) - 0.5 * (kh + (ny - 1) * step[1])
    grid = []
    for j in range(ny):
        for i in range(nx):
            grid.append((j, i, left + i * step[0] + SIDE / 2.0, top + j * step[1] + SIDE / 2.0))
    return grid, (nx, ny)


def request_url(base, lat, lon, zoom, scale, road, key):
    """The Static Maps request; the key goes last (it is stripped from the cache key)."""
    params = [("center", "%.7f,%.7f" % (lat, lon)), ("zoom", str(zoom)),
              ("size", "%dx%d" % (SIDE, SIDE)), ("scale", str(scale))]
    if road:
        # png (8-bit palette) is exact for two colours; the road mask is thresholded anyway.
        params += [("format", "png"), ("maptype", "roadmap")]
        params += [("style", s) for s in ROAD_STYLE]
    else:
        # png32: no palette quantization of the photo (plain png is png8).
        params += [("format", "png32"), ("maptype", "satellite")]
    params.append(("key", key))
    sep = "&" if "?" in base else "?"
    return base + sep + urllib.parse.urlencode(params, safe=",:")


def _fetch_patch(client, base, centre_px, zoom, scale, crop, with_road, key):
    """One kept patch (images cropped) and its centre in the stitch frame.

    The stitch frame is the world's pixels at the images' scale (u = s * x - 0.5, with
    pixel centres at integers; v likewise, negated because stitch's y points north).
    At one zoom every patch is an exact translate of the others in that frame.
    """
    lat, lon = mercator.world_to_latlon(centre_px[0], centre_px[1], zoom)
    lat, lon = float("%.7f" % lat), float("%.7f" % lon)     # what the request really says
    cx, cy = mercator.latlon_to_world(lat, lon, zoom)
    size = (SIDE * scale, SIDE * scale)
    keep = (SIDE - crop) * scale
    rgb, _ = client.get_image(request_url(base, lat, lon, zoom, scale, False, key), size)
    road = None
    if with_road:
        road_rgb, _ = client.get_image(request_url(base, lat, lon, zoom, scale, True, key), size)
        road = cv2.cvtColor(np.ascontiguousarray(road_rgb[:keep]), cv2.COLOR_RGB2GRAY)
    kept_cy = cy - SIDE / 2.0 + (SIDE - crop) / 2.0
    centre = (float(cx) * scale - 0.5, -(float(kept_cy) * scale - 0.5))
    return np.ascontiguousarray(rgb[:keep]), road, centre


def fetch_google(area, zoom, scale, key, client, bar, resolution=None, base=DEFAULT_URL,
                 overlap=0.25, crop=24, with_road=True, max_tiles=10000, params=None):
    """Fetch and stitch the box's patches in Web Mercator, then resample onto the ENU grid.

    Web Mercator is not conformal on the ellipsoid (its east and north scales differ by
    about e^2 cos^2(lat), 0.4 % at 36 deg), so patches are stitched where they really are
    translates, in world pixels, and the mosaic is warped like an EPSG:3857 raster.
    """
    if not key:
        raise FetchError("--source google needs an API key: set SATLOC_MAPS_KEY or pass "
                         "--key-file")
    if not (0.05 <= overlap <= 0.6):
        raise FetchError("--overlap must be within 0.05..0.6, got %g" % overlap)
    if not (0 <= crop < SIDE // 2):
        raise FetchError("--crop must be within 0..%d logical px, got %g" % (SIDE // 2 - 1, crop))
    grid, (nx, ny) = patch_centres(area, zoom, overlap, crop)
    total = len(grid) * (2 if with_road else 1)
    if total > max_tiles:
        raise FetchError("the box needs %d Static Maps requests (%dx%d patches) at zoom %d, "
                         "over the limit of %d (--max-tiles)" % (total, nx, ny, zoom, max_tiles))
    geo_origin = area.centre + (0.0,)
    if resolution is None:
        resolution = float("%.4g" % (mercator.ground_resolution(area.centre[0], zoom) / scale))
    bar.reset(total=total)
    patches = []
    for j, i, cx, cy in grid:
        rgb, road, centre = _fetch_patch(client, base, (cx, cy), zoom, scale, crop, with_road,
                                         key)
        patches.append(stitch.Patch(name="r%d_c%d" % (j, i), rgb=rgb, road=road, centre=centre))
        bar.update(2 if with_road else 1)
    result = stitch.stitch_patches(patches, 1.0, params)
    h, w = result.valid.shape
    left, top = result.origin[0] + 0.5, -result.origin[1] - h + 0.5    # world px edges * s
    world = mercator.world_size(zoom) * scale
    bounds = enu_bounds(area, geo_origin, resolution)
    sat = geotiff.warp_to_enu(xyz.epsg3857_dataset(w, h, left, top, world, result.rgb,
                                                   result.valid),
                              "Static Maps mosaic", "satellite", resolution, geo_origin,
                              bounds=bounds)
    road = None
    if with_road:
        grey = np.where(result.road, 0, 255).astype(np.uint8)
        warped = geotiff.warp_to_enu(
            xyz.epsg3857_dataset(w, h, left, top, world, np.dstack([grey] * 3), result.valid),
            "Static Maps road mosaic", "road", resolution, geo_origin, bounds=bounds)
        road = road_from_rgb(warped.rgb) & warped.valid
    info = {"source": "google", "url": base, "zoom": zoom, "scale": scale,
            "patches": len(grid), "grid": [nx, ny], "tiles": total,
            "pairs_aligned": int(sum(p.accepted for p in result.pairs)),
            "pairs": len(result.pairs),
            "largest_correction_px": float(np.linalg.norm(result.positions - result.approx, axis=1).max())}
    return FetchResult(rgb=sat.rgb, valid=sat.valid, road=road, origin=sat.origin,
                       geo_origin=geo_origin, resolution=resolution, info=info)
