"""Mosaic overlapping north-up map patches into a map bundle (``maps stitch``; issue 4).

The paper stitches its Google Static Maps patches with SIFT features and RANSAC
homographies. Patches here are north-up and of one scale, so each pair's homography
is reduced to a translation; the pairwise offsets are then made consistent over the
whole grid by one least-squares solve (not a chain), weakly anchored at the
approximate centres so that a patch without a good neighbour still gets placed.
The placed patches are blended with feathered weights.

PATCH_DIR/index.yaml (safe-loaded; relative file names are resolved against PATCH_DIR)::

    geo_origin: {lat: 36.2388, lon: -115.1688, alt: 0.0}  # WGS84 point of map (0, 0)
    resolution: 0.25         # m/px of the bundle; default: the patches' median
    patches:
      - file: sat_0_0.png      # satellite patch, PNG or JPEG, north-up
        road: road_0_0.png     # optional road-map patch, same size and placement,
                               #   road dark on white (as a bundle's road.png)
        centre: {lat: 36.2391, lon: -115.1695}   # approximate centre, WGS84 ...
        # centre: {x: -61.5, y: 30.0}            # ... or map-frame x east / y north (m)
        resolution: 0.25       # optional: m/px of this patch (default: the top-level one)

A patch's *centre* is the map point at the geometric middle of the image, i.e. the
continuous pixel position ((W - 1) / 2, (H - 1) / 2) with pixel centres at integers.
Either every patch has a ``road`` or none has. A patch whose resolution differs from
the bundle's by more than 0.1 % is resized to it first.
"""
import dataclasses
import math
import os
import warnings

import cv2
import numpy as np
import yaml

from satloc.geo import LocalCartesian
from satloc.mapbundle import (DEFAULT_MAX_SIDE, BundleError, open_raster, raster_to_rgb,
                              road_from_rgb, write_bundle)


class StitchError(BundleError):
    """The patch folder, its index.yaml or a patch is missing, malformed or unusable."""


@dataclasses.dataclass
class Patch:
    """One north-up patch; ``centre`` is its approximate map (x, y) in metres."""
    name: str
    rgb: np.ndarray                  # HxWx3 uint8
    centre: tuple
    road: np.ndarray = None          # HxW uint8 grey road map (dark = road), or None


@dataclasses.dataclass
class StitchParams:
    search_px: float = 40.0          # how far (px) a true offset may be from the approximate one
    min_overlap_px: int = 24         # pairs overlapping less than this (both axes) are skipped
    ratio: float = 0.75              # Lowe's ratio test
    ransac_px: float = 2.0           # RANSAC reprojection threshold
    inlier_px: float = 1.0           # final translation inlier band
    min_inliers: int = 12            # fewer inliers: the pair is rejected
    max_nontranslation_px: float = 3.0   # homography vs translation over the overlap
    prior_weight: float = 1e-3       # weight of the approximate centres vs one pair offset
    feather_px: float = 32.0         # width of the feathered border
    max_residual_px: float = 3.0     # pairs off by more after the solve are dropped
    correlation_fallback: bool = True    # area correlation where SIFT finds too little
    min_correlation: float = 0.8     # smallest accepted normalized cross-correlation peak
    min_texture_grey: float = 1.5    # a template flatter than this (grey std) is not matched


@dataclasses.dataclass
class PairOffset:
    i: int
    j: int
    offset: np.ndarray               # t_j - t_i (px, global u right / v down)
    inliers: int
    nontranslation_px: float
    accepted: bool
    reason: str = ""


@dataclasses.dataclass
class StitchResult:
    rgb: np.ndarray
    valid: np.ndarray
    road: np.ndarray                 # HxW bool, or None
    origin: tuple                    # bundle origin (lower-left corner, m)
    resolution: float
    positions: np.ndarray            # Nx2: refined top-left of each patch (global px)
    approx: np.ndarray               # Nx2: the same from the approximate centres
    pairs: list


# ---------------------------------------------------------------- pairwise offsets
def _approx_top_left(patches, resolution):
    """Global pixel frame: u = x / res, v = -y / res (centres of pixels at integers)."""
    out = []
    for p in patches:
        h, w = p.rgb.shape[:2]
        out.append((p.centre[0] / resolution - (w - 1) / 2.0,
                    -p.centre[1] / resolution - (h - 1) / 2.0))
    return np.array(out, dtype=float)


def feature_detector():
    """(detector, matcher norm, name): SIFT, as the paper stitches, where this OpenCV has it
    (cv2.SIFT_create since 4.4, the contrib module's xfeatures2d before); else ORB, which
    every OpenCV has (ROS Noetic's Ubuntu ships 4.2 without the contrib SIFT), with a warning.
    The area correlation fallback then ties what ORB misses."""
    for owner in (cv2, getattr(cv2, "xfeatures2d", None)):
        create = getattr(owner, "SIFT_create", None)
        if create is not None:
            try:
                return create(), cv2.NORM_L2, "SIFT"
            except cv2.error:  # the contrib module built without its non-free parts
                pass
    warnings.warn("maps stitch: this OpenCV (%s) has no SIFT (cv2.SIFT_create needs 4.4 or later); "
                  "matching with ORB instead" % cv2.__version__)
    return cv2.ORB_create(nfeatures=4000), cv2.NORM_HAMMING, "ORB"


def _features(patches, detector):
    feats = []
    for p in patches:
        grey = cv2.cvtColor(p.rgb, cv2.COLOR_RGB2GRAY)
        kps, desc = detector.detectAndCompute(grey, None)
        pts = np.array([k.pt for k in kps], dtype=np.float64).reshape(-1, 2)
        feats.append((pts, desc))
    return feats


def _in_box(pts, box):
    return ((pts[:, 0] >= box[0]) & (pts[:, 0] <= box[2]) &
            (pts[:, 1] >= box[1]) & (pts[:, 1] <= box[3]))


def _overlap_boxes(ti, tj, size_i, size_j, margin):
    """Overlap rectangle (global px), grown by ``margin``, in each patch's own pixels."""
    lo, hi = np.maximum(ti, tj), np.minimum(ti + size_i, tj + size_j)
    return (np.r_[lo - margin - ti, hi + margin - ti], np.r_[lo - margin - tj, hi + margin - tj],
            hi - lo)


def _nontranslation_px(H, box):
    """Largest distance, over the overlap's corners, between H and its translation at the centre."""
    corners = np.array([[box[0], box[1]], [box[2], box[1]], [box[0], box[3]], [box[2], box[3]]])
    centre = corners.mean(axis=0)
    pts = np.vstack([corners, centre]).reshape(-1, 1, 2)
    mapped = cv2.perspectiveTransform(pts, H).reshape(-1, 2)
    shift = mapped[-1] - centre
    return float(np.max(np.linalg.norm(mapped[:4] - (corners + shift), axis=1)))


def pair_offset(i, j, feats, approx, sizes, params, matcher):
    """SIFT matches in the overlap of patches i and j -> RANSAC homography -> translation."""
    box_i, box_j, extent = _overlap_boxes(approx[i], approx[j], sizes[i], sizes[j],
                                          params.search_px)
    if np.any(extent < params.min_overlap_px):
        return None
    (pi, di), (pj, dj) = feats[i], feats[j]
    if di is None or dj is None:
        return PairOffset(i, j, np.zeros(2), 0, 0.0, False, "no features")
    si, sj = _in_box(pi, box_i), _in_box(pj, box_j)
    if si.sum() < params.min_inliers or sj.sum() < params.min_inliers:
        return PairOffset(i, j, np.zeros(2), 0, 0.0, False, "too few features in the overlap")
    qi, qj = pi[si], pj[sj]
    knn = matcher.knnMatch(di[si], dj[sj], k=2)
    good = [m[0] for m in knn if len(m) == 2 and m[0].distance < params.ratio * m[1].distance]
    a = np.array([qi[m.queryIdx] for m in good]).reshape(-1, 2)
    b = np.array([qj[m.trainIdx] for m in good]).reshape(-1, 2)
    expected = approx[j] - approx[i]           # t_j - t_i = p_i - p_j for a true match
    near = np.linalg.norm((a - b) - expected, axis=1) <= params.search_px
    a, b = a[near], b[near]
    if len(a) < max(4, params.min_inliers):
        return PairOffset(i, j, np.zeros(2), len(a), 0.0, False, "too few matches")
    H, mask = cv2.findHomography(a, b, cv2.RANSAC, params.ransac_px, maxIters=2000,
                                 confidence=0.999)
    if H is None or int(mask.sum()) < params.min_inliers:
        return PairOffset(i, j, np.zeros(2), 0 if mask is None else int(mask.sum()), 0.0, False,
                          "no homography")
    nontrans = _nontranslation_px(H, box_i)
    d = (a - b)[mask.ravel() > 0]
    # The translation is the mean inlier displacement, re-banded around its median:
    # a least-squares fit of the reduced model that keeps SIFT's sub-pixel positions.
    t = np.median(d, axis=0)
    for _ in range(2):
        keep = np.linalg.norm(d - t, axis=1) <= params.inlier_px
        if keep.sum() < params.min_inliers:
            break
        t = d[keep].mean(axis=0)
    n = int(keep.sum())
    if n < params.min_inliers:
        return PairOffset(i, j, t, n, nontrans, False, "too few translation inliers")
    if nontrans > params.max_nontranslation_px:
        return PairOffset(i, j, t, n, nontrans, False, "homography is not a translation")
    return PairOffset(i, j, t, n, nontrans, True)


def _parabola_peak(left, centre, right):
    """Sub-pixel offset of a sampled maximum from its two neighbours."""
    denom = left - 2.0 * centre + right
    return 0.0 if denom >= 0 else float(np.clip(0.5 * (left - right) / denom, -0.5, 0.5))


def correlation_offset(i, j, greys, approx, sizes, params):
    """Area-correlation fallback for a pair that SIFT could not tie (smooth grass, fields):
    the overlap of patch i, shrunk by the search radius, is searched for in patch j by
    normalized cross-correlation (OpenCV's matchTemplate; the search radius is at most a
    quarter of the overlap's width), refined to sub-pixel by a
    parabola through the peak. Returns an accepted PairOffset or None."""
    box_i, _, extent = _overlap_boxes(approx[i], approx[j], sizes[i], sizes[j], 0.0)
    # The search radius leaves at least half of the overlap's width to the template.
    m = int(math.ceil(min(params.search_px, float(np.min(extent)) / 4.0)))
    x0, y0 = int(math.ceil(box_i[0])) + m, int(math.ceil(box_i[1])) + m
    x1, y1 = int(math.floor(box_i[2])) - m, int(math.floor(box_i[3])) - m
    if x1 - x0 < params.min_overlap_px or y1 - y0 < params.min_overlap_px:
        return None
    tmpl = greys[i][y0:y1, x0:x1]
    if float(tmpl.std()) < params.min_texture_grey:
        return None
    expected = approx[j] - approx[i]
    jx0, jy0 = int(round(x0 - expected[0])) - m, int(round(y0 - expected[1])) - m
    h, w = greys[j].shape
    if jx0 < 0 or jy0 < 0 or jx0 + (x1 - x0) + 2 * m > w or jy0 + (y1 - y0) + 2 * m > h:
        return None
    region = greys[j][jy0:jy0 + (y1 - y0) + 2 * m, jx0:jx0 + (x1 - x0) + 2 * m]
    score = cv2.matchTemplate(region, tmpl, cv2.TM_CCOEFF_NORMED)
    _, peak, _, (px, py) = cv2.minMaxLoc(score)
    if peak < params.min_correlation or not (0 < px < score.shape[1] - 1 and 0 < py < score.shape[0] - 1):
        return None
    dx = _parabola_peak(score[py, px - 1], peak, score[py, px + 1])
    dy = _parabola_peak(score[py - 1, px], peak, score[py + 1, px])
    offset = np.array([x0 - (jx0 + px + dx), y0 - (jy0 + py + dy)])
    # Weighted as a SIFT pair with the fewest accepted inliers: a fallback, not a peer.
    return PairOffset(i, j, offset, params.min_inliers, 0.0, True, "area correlation %.2f" % peak)


# ---------------------------------------------------------------- global solve
def solve_positions(approx, pairs, prior_weight):
    """Least squares over all accepted pair offsets plus a weak prior at ``approx``.

    Each pair adds sqrt(inliers) * (t_j - t_i - d_ij) = 0, each patch
    prior_weight * (t_i - approx_i) = 0; x and y are independent.
    Dense normal equations: a grid of a few thousand patches is still small.
    """
    n = len(approx)
    rows, rhs = [], []
    for p in pairs:
        w = math.sqrt(p.inliers)
        row = np.zeros(n)
        row[p.j], row[p.i] = w, -w
        rows.append(row)
        rhs.append(w * p.offset)
    prior = prior_weight * np.eye(n)
    A = np.vstack(rows + [prior]) if rows else prior
    b = np.vstack(rhs + [prior_weight * approx]) if rhs else prior_weight * approx
    sol, *_ = np.linalg.lstsq(A, b, rcond=None)
    return sol


def refine_positions(patches, resolution, params):
    """Approximate top-left corners, measured pair offsets and the solved corners."""
    approx = _approx_top_left(patches, resolution)
    sizes = np.array([(p.rgb.shape[1], p.rgb.shape[0]) for p in patches], dtype=float)
    detector, norm, _ = feature_detector()
    feats = _features(patches, detector)
    greys = [cv2.cvtColor(p.rgb, cv2.COLOR_RGB2GRAY) for p in patches]
    matcher = cv2.BFMatcher(norm)
    pairs = []
    for i in range(len(patches)):
        for j in range(i + 1, len(patches)):
            p = pair_offset(i, j, feats, approx, sizes, params, matcher)
            if p is not None and not p.accepted and params.correlation_fallback:
                p = correlation_offset(i, j, greys, approx, sizes, params) or p
            if p is not None:
                pairs.append(p)
    accepted = [p for p in pairs if p.accepted]
    pos = solve_positions(approx, accepted, params.prior_weight)
    # One robust pass: a pair that disagrees with the consensus is dropped.
    bad = [p for p in accepted
           if np.linalg.norm(pos[p.j] - pos[p.i] - p.offset) > params.max_residual_px]
    if bad:
        for p in bad:
            p.accepted, p.reason = False, "inconsistent with the other pairs"
        pos = solve_positions(approx, [p for p in accepted if p.accepted], params.prior_weight)
    return approx, pos, pairs


# ---------------------------------------------------------------- blending
def feather_weight(h, w, feather_px):
    """Weight rising linearly from the border to 1 at ``feather_px`` inside the patch."""
    r = np.minimum(np.arange(h) + 1.0, h - np.arange(h))[:, None]
    c = np.minimum(np.arange(w) + 1.0, w - np.arange(w))[None, :]
    return np.clip(np.minimum(r, c) / max(feather_px, 1.0), 0.0, 1.0).astype(np.float32)


def blend(patches, positions, feather_px, max_side=DEFAULT_MAX_SIDE):
    """Feathered mosaic; returns (rgb, valid, road grey or None, (u0, v0) of pixel (0, 0))."""
    sizes = np.array([(p.rgb.shape[1], p.rgb.shape[0]) for p in patches], dtype=float)
    u0, v0 = np.floor(positions.min(axis=0))
    u1, v1 = np.ceil((positions + sizes - 1).max(axis=0))
    W, H = int(u1 - u0) + 1, int(v1 - v0) + 1
    if W > max_side or H > max_side:
        raise StitchError("the placed patches span %dx%d px, over the limit of %d px a side "
                          "(are the centres and resolution right?)" % (W, H, max_side))
    with_road = patches[0].road is not None
    acc = np.zeros((H, W, 4 if with_road else 3), np.float32)
    wsum = np.zeros((H, W), np.float32)
    for p, t in zip(patches, positions):
        h, w = p.rgb.shape[:2]
        # Warp into the patch's own window of the canvas only (cheap for big mosaics).
        c0, r0 = int(math.floor(t[0] - u0)), int(math.floor(t[1] - v0))
        c1, r1 = min(W, c0 + w + 1), min(H, r0 + h + 1)
        M = np.array([[1.0, 0.0, t[0] - u0 - c0], [0.0, 1.0, t[1] - v0 - r0]])
        layers = [p.rgb.astype(np.float32)]
        if with_road:
            layers.append(p.road.astype(np.float32)[..., None])
        weight = feather_weight(h, w, feather_px)
        img = np.dstack(layers) * weight[..., None]
        warp = dict(dsize=(c1 - c0, r1 - r0), flags=cv2.INTER_LINEAR,
                    borderMode=cv2.BORDER_CONSTANT, borderValue=0)
        acc[r0:r1, c0:c1] += cv2.warpAffine(img, M, **warp).reshape(r1 - r0, c1 - c0, -1)
        wsum[r0:r1, c0:c1] += cv2.warpAffine(weight, M, **warp)
    valid = wsum > 1e-3
    out = acc / np.maximum(wsum, 1e-3)[..., None]
    rgb = np.clip(np.rint(out[..., :3]), 0, 255).astype(np.uint8)
    rgb[~valid] = 0
    road = None
    if with_road:
        road = np.where(valid, np.clip(np.rint(out[..., 3]), 0, 255), 255).astype(np.uint8)
    return rgb, valid, road, (u0, v0)


def stitch_patches(patches, resolution, params=None):
    """Align and blend ``patches`` (all at ``resolution`` m/px) into one mosaic."""
    params = params or StitchParams()
    if not patches:
        raise StitchError("no patches to stitch")
    if (patches[0].road is None) != any(p.road is None for p in patches):
        raise StitchError("either every patch has a road map or none has")
    approx, pos, pairs = refine_positions(patches, resolution, params)
    rgb, valid, road, (u0, v0) = blend(patches, pos, params.feather_px)
    h = rgb.shape[0]
    origin = ((u0 - 0.5) * resolution, -(v0 + h - 0.5) * resolution)
    road_mask = None
    if road is not None:
        road_mask = road_from_rgb(np.repeat(road[..., None], 3, axis=2))
    return StitchResult(rgb=rgb, valid=valid, road=road_mask, origin=origin,
                        resolution=resolution, positions=pos, approx=approx, pairs=pairs)


# ---------------------------------------------------------------- index.yaml
def _bad(index_path, field, why):
    return StitchError("%s: field '%s' %s" % (index_path, field, why))


def _number(v):
    return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)


def _read_image(path, field, max_side):
    ds = open_raster(path, field, max_side)
    rgb, _ = raster_to_rgb(ds, path, field)
    return rgb


def _parse_geo_origin(doc, index_path):
    geo = doc.get("geo_origin")
    if (not isinstance(geo, dict) or not _number(geo.get("lat")) or not _number(geo.get("lon"))
            or abs(geo["lat"]) > 90 or abs(geo["lon"]) > 180
            or not _number(geo.get("alt", 0.0))):
        raise _bad(index_path, "geo_origin", "must be {lat, lon[, alt]} in degrees, got %r"
                   % (geo,))
    return (float(geo["lat"]), float(geo["lon"]), float(geo.get("alt", 0.0)))


def _parse_centre(entry, k, lc, index_path):
    c = entry.get("centre")
    field = "patches[%d].centre" % k
    if isinstance(c, dict) and _number(c.get("lat")) and _number(c.get("lon")):
        x, y, _ = lc.forward(c["lat"], c["lon"], 0.0)
        return float(x), float(y)
    if isinstance(c, dict) and _number(c.get("x")) and _number(c.get("y")):
        return float(c["x"]), float(c["y"])
    raise _bad(index_path, field, "must be {lat, lon} or {x, y}, got %r" % (c,))


def rescale_patch(rgb, road, res, resolution):
    """Resize a patch (and its road map) of ``res`` m/px to ``resolution`` (if > 0.1 % off)."""
    if abs(res / resolution - 1.0) <= 1e-3:
        return rgb, road
    h, w = rgb.shape[:2]
    size = (max(1, int(round(w * res / resolution))), max(1, int(round(h * res / resolution))))
    rgb = cv2.resize(rgb, size, interpolation=cv2.INTER_AREA)
    if road is not None:
        road = cv2.resize(road, size, interpolation=cv2.INTER_AREA)
    return rgb, road


def _load_patch(entry, k, folder, lc, top_res, resolution, index_path, max_side):
    if not isinstance(entry, dict) or not isinstance(entry.get("file"), str):
        raise _bad(index_path, "patches[%d].file" % k, "must be an image file name")
    res = entry.get("resolution", top_res)
    if not (_number(res) and res > 0):
        raise _bad(index_path, "patches[%d].resolution" % k, "must be > 0 m/px, got %r" % (res,))
    rgb = _read_image(os.path.join(folder, entry["file"]), "patches[%d].file" % k, max_side)
    road = None
    if entry.get("road") is not None:
        if not isinstance(entry["road"], str):
            raise _bad(index_path, "patches[%d].road" % k, "must be an image file name")
        road_path = os.path.join(folder, entry["road"])
        road_rgb = _read_image(road_path, "patches[%d].road" % k, max_side)
        if road_rgb.shape != rgb.shape:
            raise _bad(index_path, "patches[%d].road" % k, "%s is %dx%d px but its satellite "
                       "patch is %dx%d px" % (road_path, road_rgb.shape[1], road_rgb.shape[0],
                                              rgb.shape[1], rgb.shape[0]))
        road = cv2.cvtColor(road_rgb, cv2.COLOR_RGB2GRAY)
    rgb, road = rescale_patch(rgb, road, res, resolution)
    return Patch(name=entry["file"], rgb=rgb, road=road,
                 centre=_parse_centre(entry, k, lc, index_path))


def load_patches(patch_dir, max_side=4096):
    """Read PATCH_DIR/index.yaml and its patches: (patches, resolution, geo_origin)."""
    index_path = os.path.join(patch_dir, "index.yaml")
    if not os.path.isfile(index_path):
        raise StitchError("%s: index.yaml not found" % index_path)
    try:
        with open(index_path, encoding="utf-8") as f:
            doc = yaml.safe_load(f)
    except (yaml.YAMLError, UnicodeDecodeError, OSError) as e:
        raise StitchError("%s: cannot read it as YAML (%s)" % (index_path, e))
    if not isinstance(doc, dict):
        raise StitchError("%s: expected a mapping with geo_origin and patches" % index_path)
    geo = _parse_geo_origin(doc, index_path)
    entries = doc.get("patches")
    if not isinstance(entries, list) or not entries:
        raise _bad(index_path, "patches", "must be a non-empty list")
    top_res = doc.get("resolution")
    per_patch = [e.get("resolution", top_res) if isinstance(e, dict) else None for e in entries]
    if top_res is None:
        nums = [r for r in per_patch if _number(r) and r > 0]
        if len(nums) != len(entries):
            raise _bad(index_path, "resolution", "is missing (top level or on every patch)")
        resolution = float(np.median(nums))
    elif not (_number(top_res) and top_res > 0):
        raise _bad(index_path, "resolution", "must be > 0 m/px, got %r" % (top_res,))
    else:
        resolution = float(top_res)
    lc = LocalCartesian(*geo)
    patches = [_load_patch(e, k, patch_dir, lc, top_res, resolution, index_path, max_side)
               for k, e in enumerate(entries)]
    return patches, resolution, geo


def stitch_folder(patch_dir, out, params=None):
    """``maps stitch``: PATCH_DIR (index.yaml + patches) -> bundle at ``out``."""
    patches, resolution, geo = load_patches(patch_dir)
    result = stitch_patches(patches, resolution, params)
    write_bundle(out, result.rgb, resolution, result.origin, geo, road=result.road,
                 satellite_valid=result.valid)
    return result


# ---------------------------------------------------------------- known-offset patches
def cut_grid_patches(image, rows, cols, size, overlap, max_offset_px, rng, resolution=1.0):
    """Cut a rows x cols grid of size x size patches with random sub-pixel offsets.

    Patch (r, c) nominally starts at (c, r) * size * (1 - overlap) + max_offset_px; its
    true start adds a uniform offset in [-max_offset_px, max_offset_px] per axis, and it
    is resampled there (bicubic). Returns the patches (approximate centre = the nominal
    one, in the map frame whose pixel (u, v) is at x = u * res, y = -v * res) and the
    true top-left corners (Nx2 px) to measure a stitch against.
    """
    step = size * (1.0 - overlap)
    need = (np.array([cols, rows]) - 1) * step + size + 2 * max_offset_px
    if need[0] > image.shape[1] or need[1] > image.shape[0]:
        raise ValueError("a %dx%d grid of %d px patches needs %dx%d px, image is %dx%d"
                         % (rows, cols, size, need[0], need[1], image.shape[1], image.shape[0]))
    patches, truth = [], []
    for r in range(rows):
        for c in range(cols):
            nominal = np.array([c * step, r * step]) + max_offset_px
            true = nominal + rng.uniform(-max_offset_px, max_offset_px, 2)
            M = np.array([[1.0, 0.0, true[0]], [0.0, 1.0, true[1]]])
            cut = cv2.warpAffine(image, M, (size, size), flags=cv2.INTER_CUBIC |
                                 cv2.WARP_INVERSE_MAP, borderMode=cv2.BORDER_REFLECT)
            centre = ((nominal[0] + (size - 1) / 2.0) * resolution,
                      -(nominal[1] + (size - 1) / 2.0) * resolution)
            patches.append(Patch(name="p_%d_%d" % (r, c), rgb=cut, centre=centre))
            truth.append(true)
    return patches, np.array(truth)


def offset_errors(positions, truth):
    """Per-patch placement error (px) with the common shift removed (no absolute reference)."""
    d = np.asarray(positions) - np.asarray(truth)
    return np.linalg.norm(d - d.mean(axis=0), axis=1)
