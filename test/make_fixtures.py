#!/usr/bin/python3
"""Make the test fixtures from the real public data in ../shared/data (run at build time).

  make_fixtures.py --shared DIR --out DIR

OUT/vegas/ is the SpaceNet Vegas tile imported at 0.25 m/px (maps import-geotiff) with
its GeoJSON road centre-lines rasterized into road.png (maps rasterize-roads). The same
library functions as the CLI are called, so building the fixtures tests the tools too.
OUT/ci_small/ is the simulator's ci_small drive (simulate --preset ci_small), made once
here so that the rostests that play it do not race to make it, and OUT/ci_small_raw/ the same
drive as distorted image_raw (--raw), for the live path's test; it needs the compiled
simulator (satloc._sim); without it, making the fixtures fails with a message.
A fixture is remade only when an input (data or tool source) is newer than it. If the
shared data is missing, the Vegas bundle is skipped with a message (`make test` then
stops on the missing data itself).
"""
import argparse
import glob
import os
import subprocess
import sys

HERE = os.path.dirname(os.path.realpath(__file__))
sys.path.insert(0, os.path.join(HERE, "..", "src"))

from satloc import geotiff, roads  # noqa: E402
from satloc.mapbundle import BundleError, write_bundle  # noqa: E402

VEGAS_TIF = "spacenet_vegas_img0/RGB-PanSharpen_AOI_2_Vegas_img0.tif"
VEGAS_GEOJSON = "spacenet_vegas_img0/AOI_2_Vegas_img0.geojson"
VEGAS_RESOLUTION = 0.25


def up_to_date(outputs, inputs):
    """True when every output exists and is newer than every input."""
    if not all(os.path.isfile(p) for p in outputs):
        return False
    newest_input = max(os.path.getmtime(p) for p in inputs)
    return min(os.path.getmtime(p) for p in outputs) > newest_input


def make_vegas(shared, out):
    tif, geojson = os.path.join(shared, VEGAS_TIF), os.path.join(shared, VEGAS_GEOJSON)
    missing = [p for p in (tif, geojson) if not os.path.isfile(p)]
    if missing:
        print("make_fixtures: skipping vegas: %s missing" % ", ".join(missing))
        return
    folder = os.path.join(out, "vegas")
    tool_sources = glob.glob(os.path.join(HERE, "..", "src", "satloc", "*.py")) + [__file__]
    outputs = [os.path.join(folder, n) for n in ("map.yaml", "satellite.png", "road.png")]
    # road.png is written after satellite.png: an interrupted run leaves it older.
    if (up_to_date(outputs, [tif, geojson] + tool_sources)
            and up_to_date(outputs[2:], outputs[1:2])):
        print("make_fixtures: vegas up to date in %s" % folder)
        return
    result = geotiff.import_geotiff(tif, VEGAS_RESOLUTION)
    write_bundle(folder, result.rgb, result.resolution, result.origin, result.geo_origin,
                 satellite_valid=result.valid)
    _, summary = roads.rasterize_roads(geojson, folder)
    print("make_fixtures: vegas -> %s (%dx%d px at %g m/px, %.1f %% road)"
          % (folder, summary["width"], summary["height"], VEGAS_RESOLUTION, summary["road_pct"]))


def make_ci_small(out, name="ci_small", raw=False):
    """The ci_small drive, through the simulate tool itself (so this also tests the tool);
    raw: its distorted image_raw version (simulate --raw), for the live path's test."""
    from satloc.sim import native
    try:
        _sim = native.load()  # the compiled renderer, in the devel space
    except ImportError as e:
        raise OSError("ci_small needs the simulator, which is not built (%s)" % e)
    folder = os.path.join(out, name)
    sim_sources = (glob.glob(os.path.join(HERE, "..", "src", "satloc", "sim", "**", "*"), recursive=True)
                   + [_sim.__file__, __file__])
    outputs = [os.path.join(folder, n) for n in ("drive.bag", "ground_truth.tum", "map/map.yaml")]
    if up_to_date(outputs, [p for p in sim_sources if os.path.isfile(p)]):
        print("make_fixtures: %s up to date in %s" % (name, folder))
        return
    tool = os.path.join(HERE, "..", "scripts", "simulate")
    subprocess.run([sys.executable, tool, "--preset", "ci_small", "--out", folder, "--quiet"]
                   + (["--raw"] if raw else []), check=True)
    print("make_fixtures: %s -> %s" % (name, folder))


def main():
    parser = argparse.ArgumentParser(prog="make_fixtures", description=__doc__.split("\n")[0])
    parser.add_argument("--shared", required=True, help="folder of the shared real data")
    parser.add_argument("--out", required=True, help="fixtures folder to fill")
    args = parser.parse_args()
    os.makedirs(args.out, exist_ok=True)
    try:
        if os.path.isdir(args.shared):
            make_vegas(args.shared, args.out)
        else:
            print("make_fixtures: skipping the Vegas bundle: shared data folder %s missing"
                  % args.shared)
        make_ci_small(args.out)
        make_ci_small(args.out, "ci_small_raw", raw=True)
    except (BundleError, roads.RoadsError, OSError, subprocess.CalledProcessError) as e:
        print("make_fixtures: error: %s" % e, file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
