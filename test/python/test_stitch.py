"""maps stitch: patches cut with known offsets from the real SpaceNet Vegas tile."""
import os
import subprocess

import cv2
import numpy as np
import pytest

from satloc import stitch
from satloc.geo import LocalCartesian
from satloc.mapbundle import load_bundle, open_raster, raster_to_rgb

REPO = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
SHARED = os.environ.get("SATLOC_SHARED_DATA", os.path.join(REPO, "..", "shared", "data"))
TIF = os.path.join(SHARED, "spacenet_vegas_img0", "RGB-PanSharpen_AOI_2_Vegas_img0.tif")
MAPS = os.path.join(REPO, "scripts", "maps")
RES = 0.25
LOGO_ROW = 1160          # rows from here down carry the burned-in logo strip
GEO = (36.2388, -115.1688, 0.0)


@pytest.fixture(scope="module")
def vegas():
    if not os.path.isfile(TIF):
        pytest.skip("shared Vegas tile missing: %s" % TIF)
    rgb, _ = raster_to_rgb(open_raster(TIF, "tile"), TIF, "tile")
    return np.ascontiguousarray(rgb[:LOGO_ROW])


def run_maps(*args):
    env = dict(os.environ, PYTHONPATH=os.path.join(REPO, "src"), PYENV_VERSION="system")
    return subprocess.run([MAPS] + list(args), capture_output=True, text=True, env=env,
                          timeout=120)


def write_patch_dir(folder, patches, with_road, lat_lon):
    """index.yaml in the documented format, with the centres as lat/lon or map x/y."""
    lc = LocalCartesian(*GEO)
    lines = ["geo_origin: {lat: %r, lon: %r, alt: 0.0}" % GEO[:2], "resolution: %r" % RES,
             "patches:"]
    for p in patches:
        cv2.imwrite(os.path.join(folder, p.name + ".png"), cv2.cvtColor(p.rgb, cv2.COLOR_RGB2BGR))
        lines.append("  - file: %s.png" % p.name)
        if with_road:
            road = np.where(cv2.cvtColor(p.rgb, cv2.COLOR_RGB2GRAY) < 40, 0, 255).astype(np.uint8)
            cv2.imwrite(os.path.join(folder, p.name + "_road.png"), road)
            lines.append("    road: %s_road.png" % p.name)
        if lat_lon:
            lat, lon, _ = lc.reverse(p.centre[0], p.centre[1], 0.0)
            lines.append("    centre: {lat: %r, lon: %r}" % (float(lat), float(lon)))
        else:
            lines.append("    centre: {x: %r, y: %r}" % p.centre)
    with open(os.path.join(folder, "index.yaml"), "w") as f:
        f.write("\n".join(lines) + "\n")


def degrade(patches, rng):
    """Per-patch gain/offset, sensor noise and JPEG at quality 75, as real patches differ."""
    for p in patches:
        im = p.rgb.astype(float) * rng.uniform(0.8, 1.2) + rng.uniform(-15, 15)
        im = np.clip(im + rng.normal(0.0, 3.0, im.shape), 0, 255).astype(np.uint8)
        ok, buf = cv2.imencode(".jpg", im, [cv2.IMWRITE_JPEG_QUALITY, 75])
        p.rgb = cv2.imdecode(buf, cv2.IMREAD_COLOR)


@pytest.mark.parametrize("degraded", [False, True])
def test_recovers_known_offsets_within_bounds(vegas, degraded):
    """3x3 grid, 400 px patches, 25 % overlap, unknown offsets up to +/-15 px (seeded)."""
    rng = np.random.default_rng(4)
    patches, truth = stitch.cut_grid_patches(vegas, 3, 3, 400, 0.25, 15.0, rng, RES)
    if degraded:
        degrade(patches, rng)
    approx_err = stitch.offset_errors(stitch._approx_top_left(patches, RES), truth)
    result = stitch.stitch_patches(patches, RES)
    err = stitch.offset_errors(result.positions, truth)
    print("stitch%s: approx median %.2f px -> median %.3f px, max %.3f px, %d/%d pairs"
          % (" (degraded)" if degraded else "", np.median(approx_err), np.median(err), err.max(),
             sum(p.accepted for p in result.pairs), len(result.pairs)))
    assert np.median(approx_err) > 5.0           # the offsets really had to be found
    assert np.median(err) <= 0.5
    assert err.max() <= 1.5
    # Each side neighbour pair (12 in a 3x3 grid) is aligned.
    sides = [p for p in result.pairs if p.accepted and (p.j - p.i in (1, 3))]
    assert len(sides) >= 12


def test_mosaic_reproduces_the_tile(vegas):
    """The blended mosaic equals the source image where it was placed (sub-pixel resampled)."""
    rng = np.random.default_rng(7)
    patches, truth = stitch.cut_grid_patches(vegas, 2, 2, 360, 0.3, 10.0, rng, RES)
    result = stitch.stitch_patches(patches, RES)
    # Mosaic pixel (0, 0) is global (u0, v0); the first patch is at truth[0] in the image.
    u0 = np.floor(result.positions.min(axis=0))
    shift = truth[0] - (result.positions[0] - u0)          # image position of mosaic (0, 0)
    h, w = result.valid.shape
    M = np.array([[1.0, 0.0, shift[0]], [0.0, 1.0, shift[1]]])
    expect = cv2.warpAffine(vegas, M, (w, h), flags=cv2.INTER_LINEAR | cv2.WARP_INVERSE_MAP)
    inner = cv2.erode(result.valid.astype(np.uint8), np.ones((9, 9), np.uint8)) > 0
    diff = np.abs(result.rgb.astype(float) - expect.astype(float)).mean(axis=2)[inner]
    print("mosaic vs tile: mean abs diff %.2f grey levels" % diff.mean())
    assert diff.mean() < 6.0
    assert result.valid.mean() > 0.9


def test_cli_with_lat_lon_centres_and_road(vegas, tmp_path):
    rng = np.random.default_rng(11)
    patches, truth = stitch.cut_grid_patches(vegas, 2, 3, 400, 0.25, 12.0, rng, RES)
    write_patch_dir(str(tmp_path), patches, with_road=True, lat_lon=True)
    out = str(tmp_path / "bundle")
    r = run_maps("stitch", str(tmp_path), "--out", out)
    assert r.returncode == 0, r.stderr
    print(r.stdout.strip())
    b = load_bundle(out)
    assert b.road is not None and b.road.shape == b.satellite.shape[:2]
    assert b.geo_origin[:2] == pytest.approx(GEO[:2])
    # Road pixels were drawn where the satellite patches are dark: the same placement.
    grey = cv2.cvtColor(b.satellite, cv2.COLOR_RGB2GRAY)
    inner = cv2.erode(b.satellite_valid.astype(np.uint8), np.ones((9, 9), np.uint8)) > 0
    agree = ((grey < 40) == b.road)[inner].mean()
    print("road vs satellite agreement %.3f" % agree)
    assert agree > 0.97
    # The map frame here is the tile's pixel grid (x = u * res, y = -v * res). With only
    # relative offsets measured, the weak prior fixes the mean placement at the mean of
    # the approximate corners, so the mosaic's pixel (0, 0) is predictable to a pixel.
    approx = stitch._approx_top_left(patches, RES)
    placed = truth + (approx - truth).mean(axis=0)
    x0, y0 = b.pixel_to_map(0, 0)
    corner = np.array([x0 / RES, -y0 / RES])
    print("mosaic corner %s, predicted %s" % (corner, placed.min(axis=0)))
    assert np.all(np.abs(corner - placed.min(axis=0)) <= 1.0)


def test_disconnected_patch_is_placed_by_its_prior(vegas):
    """A patch with no overlap keeps its approximate centre; the others still align."""
    rng = np.random.default_rng(3)
    patches, truth = stitch.cut_grid_patches(vegas, 1, 2, 400, 0.25, 10.0, rng, RES)
    far = stitch.Patch(name="far", rgb=vegas[:200, :200].copy(), centre=(400.0, -100.0))
    result = stitch.stitch_patches(patches + [far], RES)
    assert np.allclose(result.positions[2], result.approx[2], atol=1e-6)
    d = result.positions[:2] - truth
    assert np.linalg.norm((d[1] - d[0])) < 0.5


@pytest.mark.parametrize("index, message", [
    (None, "index.yaml not found"),
    ("patches: []\ngeo_origin: {lat: 1, lon: 2}\nresolution: 0.3\n", "'patches'"),
    ("geo_origin: {lat: 100, lon: 2}\npatches: [{file: a.png}]\n", "'geo_origin'"),
    ("geo_origin: {lat: 1, lon: 2}\npatches: [{file: a.png, centre: {x: 0, y: 0}}]\n",
     "'resolution'"),
    ("geo_origin: {lat: 1, lon: 2}\nresolution: 0.3\npatches: [{file: missing.png, "
     "centre: {x: 0, y: 0}}]\n", "missing.png"),
    ("geo_origin: {lat: 1, lon: 2}\nresolution: 0.3\npatches: [{file: a.png, centre: [1, 2]}]\n",
     "patches[0].centre"),
    ("geo_origin: {lat: 1, lon: 2}\nresolution: 0.3\npatches: [{file: html.png, "
     "centre: {x: 0, y: 0}}]\n", "html.png"),
    ("!!python/object/apply:os.system ['true']\n", "index.yaml"),
])
def test_bad_index_gives_clear_error(tmp_path, index, message):
    cv2.imwrite(str(tmp_path / "a.png"), np.full((64, 64, 3), 128, np.uint8))
    (tmp_path / "html.png").write_text("<html>not an image</html>")
    if index is not None:
        (tmp_path / "index.yaml").write_text(index)
    r = run_maps("stitch", str(tmp_path), "--out", str(tmp_path / "out"))
    assert r.returncode == 2
    assert r.stderr.startswith("maps: error: ") and message in r.stderr, r.stderr
    assert "Traceback" not in r.stderr
    assert not (tmp_path / "out" / "map.yaml").exists()


def smooth_field(shape, rng, sigma_px=8.0):
    """Blurred noise: grass and fields as a 0.25 m/px satellite shows them (little for SIFT)."""
    grey = cv2.GaussianBlur(rng.normal(0.0, 1.0, shape), (0, 0), sigma_px)
    grey = 110 + 14 * grey / grey.std()
    return np.repeat(np.clip(grey, 0, 255).astype(np.uint8)[:, :, None], 3, axis=2)


def test_area_correlation_ties_patches_that_sift_cannot():
    rng = np.random.default_rng(11)
    field = smooth_field((520, 900), rng)
    patches, truth = stitch.cut_grid_patches(field, 1, 2, 400, 0.25, 10.0, rng, RES)
    without = stitch.stitch_patches(patches, RES, stitch.StitchParams(correlation_fallback=False))
    assert not any(p.accepted for p in without.pairs)       # SIFT alone cannot tie them
    result = stitch.stitch_patches(patches, RES)
    assert [p.reason.split(" ")[:2] for p in result.pairs if p.accepted] == [["area", "correlation"]]
    assert stitch.offset_errors(result.positions, truth).max() < 0.25
    assert stitch.offset_errors(without.positions, truth).max() > 1.0


def test_flat_overlap_is_not_correlated():
    """A featureless overlap (one grey) has no correlation peak: the prior places the patch."""
    flat = np.full((520, 900, 3), 120, np.uint8)
    rng = np.random.default_rng(12)
    patches, _ = stitch.cut_grid_patches(flat, 1, 2, 400, 0.25, 10.0, rng, RES)
    result = stitch.stitch_patches(patches, RES)
    assert not any(p.accepted for p in result.pairs)
    assert np.allclose(result.positions, result.approx, atol=1e-6)


@pytest.mark.parametrize("degraded", [False, True])
def test_without_sift_orb_still_recovers_the_offsets(vegas, degraded, monkeypatch):
    """An OpenCV before 4.4 (ROS Noetic's Ubuntu) has no cv2.SIFT_create: stitch says so and
    matches with ORB, to the same bounds on the same seeded grid."""
    monkeypatch.delattr(cv2, "SIFT_create")
    if hasattr(cv2, "xfeatures2d"):
        monkeypatch.delattr(cv2, "xfeatures2d")
    rng = np.random.default_rng(4)
    patches, truth = stitch.cut_grid_patches(vegas, 3, 3, 400, 0.25, 15.0, rng, RES)
    if degraded:
        degrade(patches, rng)
    with pytest.warns(UserWarning, match="no SIFT"):
        result = stitch.stitch_patches(patches, RES)
        assert stitch.feature_detector()[2] == "ORB"
    err = stitch.offset_errors(result.positions, truth)
    print("stitch with ORB%s: median %.3f px, max %.3f px" % (" (degraded)" if degraded else "",
                                                            np.median(err), err.max()))
    assert np.median(err) <= 0.5
    assert err.max() <= 1.5
