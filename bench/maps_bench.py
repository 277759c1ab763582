#!/usr/bin/python3
"""Map benchmarks (DESIGN §9, maps.json): the stitch figures.

  bench/maps_bench.py OUT.json [--runs N] [--grid N] [--patch PX] [--sim-patches DIR]...

Patches are cut from the real SpaceNet Vegas tile (logo strip excluded) in an N x N
grid with 25 % overlap and random sub-pixel offsets of up to +/-15 px from their
nominal centres (seeds 0..runs-1), then stitched; the error of a patch is its
placement error with the mosaic's common shift removed. ``median_err_px`` and
``max_err_px`` are over all patches of all runs; ``tiles`` is the patches per mosaic.
With --sim-patches (a simulator dataset's satellite_patches/, whose truth.yaml holds the
true top-left pixels), the same errors for each such set go to ``stitch_sim``.
Other maps.json keys already in OUT.json are kept (bench/maps_load.py writes the load ones).
"""
import argparse
import json
import os
import sys
import tempfile
import time

_SRC = os.path.join(os.path.dirname(os.path.realpath(__file__)), "..", "src")
if os.path.isdir(os.path.join(_SRC, "satloc")):
    sys.path.insert(0, _SRC)

import numpy as np  # noqa: E402

from satloc import stitch  # noqa: E402
from satloc.mapbundle import BundleError, open_raster, raster_to_rgb  # noqa: E402

REPO = os.path.dirname(os.path.dirname(os.path.realpath(__file__)))
SHARED = os.environ.get("SATLOC_SHARED_DATA", os.path.join(REPO, "..", "shared", "data"))
TIF = os.path.join(SHARED, "spacenet_vegas_img0", "RGB-PanSharpen_AOI_2_Vegas_img0.tif")
LOGO_ROW = 1160          # the burned-in logo strip starts below this row
RES = 0.25


def stitch_figures(runs, grid, patch):
    rgb, _ = raster_to_rgb(open_raster(TIF, "tile"), TIF, "tile")
    rgb = np.ascontiguousarray(rgb[:LOGO_ROW])
    errors, seconds = [], []
    for seed in range(runs):
        rng = np.random.default_rng(seed)
        patches, truth = stitch.cut_grid_patches(rgb, grid, grid, patch, 0.25, 15.0, rng, RES)
        t = time.perf_counter()
        result = stitch.stitch_patches(patches, RES)
        seconds.append(time.perf_counter() - t)
        errors.append(stitch.offset_errors(result.positions, truth))
    errors = np.concatenate(errors)
    return ({"median_err_px": round(float(np.median(errors)), 4),
             "max_err_px": round(float(errors.max()), 4), "tiles": grid * grid},
            float(np.median(seconds)))


def sim_stitch_figures(folders):
    """Stitch errors over simulator patch sets (index.yaml + truth.yaml beside the patches)."""
    import yaml
    errors, tiles = [], []
    for folder in folders:
        patches, resolution, _ = stitch.load_patches(folder)
        with open(os.path.join(folder, "truth.yaml")) as f:
            truth = {t["file"]: (t["col"], t["row"]) for t in yaml.safe_load(f)["patches"]}
        result = stitch.stitch_patches(patches, resolution)
        true = np.array([truth[p.name] for p in patches], dtype=float)
        errors.append(stitch.offset_errors(result.positions, true))
        tiles.append(len(patches))
    errors = np.concatenate(errors)
    return {"median_err_px": round(float(np.median(errors)), 4),
            "max_err_px": round(float(errors.max()), 4), "tiles": int(np.median(tiles)),
            "sets": len(folders)}


def write_json(path, doc):
    folder = os.path.dirname(os.path.abspath(path))
    os.makedirs(folder, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=".tmp-", suffix=".json", dir=folder)
    with os.fdopen(fd, "w") as f:
        json.dump(doc, f, indent=2, sort_keys=True)
        f.write("\n")
    os.replace(tmp, path)


def main(argv=None):
    p = argparse.ArgumentParser(prog="maps_bench", description=__doc__.splitlines()[0])
    p.add_argument("out", metavar="OUT.json")
    p.add_argument("--runs", type=int, default=5)
    p.add_argument("--grid", type=int, default=4)
    p.add_argument("--patch", type=int, default=320)
    p.add_argument("--sim-patches", action="append", default=[], metavar="DIR",
                   help="a simulator satellite_patches folder (repeatable)")
    args = p.parse_args(argv)
    if not os.path.isfile(TIF):
        print("maps_bench: error: the shared Vegas tile is missing: %s" % TIF, file=sys.stderr)
        return 2
    doc = {}
    if os.path.isfile(args.out):
        try:
            with open(args.out) as f:
                doc = json.load(f)
        except (OSError, ValueError):
            doc = {}
    try:
        doc["stitch"], sec = stitch_figures(args.runs, args.grid, args.patch)
        if args.sim_patches:
            doc["stitch_sim"] = sim_stitch_figures(args.sim_patches)
            print("stitch_sim: %s" % doc["stitch_sim"])
        write_json(args.out, doc)
    except (BundleError, ValueError, OSError, KeyError) as e:
        print("maps_bench: error: %s" % e, file=sys.stderr)
        return 2
    s = doc["stitch"]
    print("stitch: %d runs of %dx%d patches of %d px: median %.3f px, max %.3f px, %.2f s per "
          "mosaic -> %s" % (args.runs, args.grid, args.grid, args.patch, s["median_err_px"],
                            s["max_err_px"], sec, args.out))
    return 0


if __name__ == "__main__":
    sys.exit(main())
