"""The satellite image: another capture of the same world, and the road mask.

The ortho render is area-averaged (supersampled), then made into a different capture than
the ground the cameras see: its own world (satloc.sim.capture: markings repainted or
missing, resurfaced patches), other cars (the parked ones partly moved, other moving ones),
a registration error, optical blur, a colour, brightness and contrast shift, and JPEG
compression. The road mask is the true road geometry on the bundle's grid.
"""
import math

import cv2
import numpy as np

from satloc.sim import capture, scenery


def capture_cars(world, rng):
    """Cars present at the satellite capture: the parked cars that did not move (the drive's
    own rows), a share satellite.changes.parked_moved of them elsewhere (half parked at
    another place along the roads, half gone), and moving cars at random places on the
    roads."""
    rows = capture.parked_cars(world, rng).tolist()
    per_km = world.world['traffic']['moving_per_km'] + 0.3 * world.world['traffic']['parked_per_km']
    for e in world.net.edges:
        pts = e['points']
        length = float(np.sum(np.hypot(*np.diff(pts, axis=0).T)))
        for s in rng.uniform(0, length, rng.poisson(per_km * length / 1000.0)):
            x, y, h = scenery._along(pts, np.array([s]))
            side = 1.0 if rng.random() < 0.5 else -1.0
            lane = e['width'] / max(1, e['lanes'])
            px, py = x[0] - math.sin(h[0]) * side * lane / 2, y[0] + math.cos(h[0]) * side * lane / 2
            rows += scenery.car(px, py, float(world.height([px], [py])[0]), h[0] + (math.pi if side > 0 else 0.0),
                                scenery.CAR_COLOURS[int(rng.integers(len(scenery.CAR_COLOURS)))],
                                int(rng.integers(1, 2**31)))
    return np.array(rows, float).reshape(-1, 14)


def render_satellite(world, rng, supersample=2):
    """Returns (satellite RGB uint8, road mask bool, visible-surface labels, the applied
    misregistration (dx, dy) in metres)."""
    sat = world.world['satellite']
    res = float(sat['resolution_m'])
    (x0, y0), (w, h) = world.sat_origin, world.sat_size
    angle = rng.uniform(0, 2 * math.pi)
    mis = rng.uniform(0, float(sat['misregistration_m']))
    dx, dy = mis * math.cos(angle), mis * math.sin(angle)
    extra = capture_cars(world, rng)
    scene = capture.capture_scene(world, rng)
    # The content is rendered at the shifted place but labelled with the true origin:
    # that is the misregistration of the image against its georeference.
    # The capture's own sun (another time of day): by default 120 deg clockwise from the drive's.
    from satloc.sim.builder import compass_to_map, map_to_compass
    bearing = sat['sun_azimuth_deg']
    if bearing is None:
        bearing = map_to_compass(world.sun_azimuth) + 120.0
    rgb, _, label = scene.render_ortho(extra, x0 + dx, y0 + dy, w, h, res, supersample,
                                       sun_azimuth=compass_to_map(bearing),
                                       sun_elevation=math.radians(sat['sun_elevation_deg']))
    shift = float(sat['appearance_shift'])
    gain = 1.0 + shift * rng.uniform(-0.35, 0.35, 3)          # white balance of another sensor
    contrast = 1.0 + shift * rng.uniform(-0.5, 0.3)
    brightness = 1.0 + shift * rng.uniform(-0.4, 0.4)
    lin = np.clip(rgb * gain * brightness * 1.25, 0, None)
    mean = lin.mean()
    lin = np.clip(mean + (lin - mean) * contrast, 0, 1)
    img = (255.0 * lin ** (1 / 2.2)).astype(np.float32)
    if sat['blur_px'] > 0:
        img = cv2.GaussianBlur(img, (0, 0), float(sat['blur_px']))
    img = np.clip(img + rng.normal(0, 1.5, img.shape), 0, 255).astype(np.uint8)
    ok, buf = cv2.imencode('.jpg', img[:, :, ::-1], [cv2.IMWRITE_JPEG_QUALITY, int(sat['jpeg_quality'])])
    img = cv2.imdecode(buf, cv2.IMREAD_COLOR)[:, :, ::-1].copy()
    road = road_mask(world, x0, y0, w, h, res)
    return img, road, label, (dx, dy)


def road_mask(world, x0, y0, w, h, res):
    """True where the pixel centre is on asphalt (the map bundle's convention)."""
    xs = x0 + (np.arange(w) + 0.5) * res
    ys = y0 + (h - np.arange(h) - 0.5) * res
    gx, gy = np.meshgrid(xs, ys)
    road, _, _, dist = world.scene.road_query(np.c_[gx.ravel(), gy.ravel()])
    widths = np.array([e['width'] for e in world.net.edges] + [0.0])
    return (dist < 0.5 * widths[road]).reshape(h, w) & (road >= 0).reshape(h, w)


def write_patches(folder, image, origin, resolution, geo_origin, rng, size=640, overlap=128, jitter_px=6):
    """The satellite image as overlapping `size` x `size` patches, as a Static Maps
    download gives them: index.yaml lists each patch's nominal centre (lat, lon), but the
    patches were cut `jitter_px` pixels or less away from it (the unknown offsets the
    stitching tool has to find). truth.yaml keeps the true top-left pixels for tests.
    """
    import os

    import yaml

    from satloc.geo import LocalCartesian
    h, w = image.shape[:2]
    if h < size or w < size:
        return 0
    os.makedirs(folder, exist_ok=True)
    step = size - overlap

    def starts(n):
        s = list(range(0, n - size + 1, step))
        return s if s[-1] == n - size else s + [n - size]
    local = LocalCartesian(geo_origin[0], geo_origin[1], 0.0)
    index, truth = [], []
    for i, r0 in enumerate(starts(h)):
        for j, c0 in enumerate(starts(w)):
            dr, dc = (int(v) for v in rng.integers(-jitter_px, jitter_px + 1, 2))
            r, c = min(max(r0 + dr, 0), h - size), min(max(c0 + dc, 0), w - size)
            name = 'patch_%03d_%03d.png' % (i, j)
            cv2.imwrite(os.path.join(folder, name), image[r:r + size, c:c + size, ::-1])
            x = origin[0] + (c0 + size / 2.0) * resolution   # nominal: without the offset
            y = origin[1] + (h - r0 - size / 2.0) * resolution
            lat, lon, _ = local.reverse(x, y, 0.0)
            index.append({'file': name, 'centre': {'lat': float(lat), 'lon': float(lon)}})
            truth.append({'file': name, 'row': int(r), 'col': int(c)})
    with open(os.path.join(folder, 'index.yaml'), 'w') as f:
        yaml.safe_dump({'resolution': float(resolution), 'size_px': size,
                        'geo_origin': {'lat': float(geo_origin[0]), 'lon': float(geo_origin[1])},
                        'patches': index}, f, sort_keys=False)
    with open(os.path.join(folder, 'truth.yaml'), 'w') as f:
        yaml.safe_dump({'image': 'map/satellite.png', 'patches': truth}, f, sort_keys=False)
    return len(index)
