#!/usr/bin/python3
"""Seed corpora of the fuzzing targets (test/fuzz), made from the real data in
../shared/data and from the repository's own configs, in the input formats of
test/fuzz/fuzz_inputs.h (C++ targets) and test/fuzz/py_targets.py (Python targets).

Usage: make_seeds.py --shared DIR --out DIR      (writes OUT/<target>/<seed>)

Seeds are small (tiny crops of the real images), generated at run time, never committed.
"""
import argparse
import json
import os
import struct
import sys

import cv2
import numpy as np
from osgeo import gdal, osr

gdal.UseExceptions()
SEPARATOR = b"\n#--satloc-fuzz-file--#\n"   # fuzz_inputs.h kFileSeparator
REPO = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

MAP_YAML = b"""satellite: satellite.png
road: road.png
road_negate: false
resolution: 0.25
origin: [-2.0, -1.0, 0.0]
geo_origin: {lat: 40.52, lon: -74.46, alt: 0.0}
"""
GEO_YAML = b"""satellite: satellite.png
road: road.png
resolution: 0.5
geo_origin: {lat: 36.25, lon: -115.31}
"""


def crop(path, size, flags=cv2.IMREAD_COLOR):
    img = cv2.imread(path, flags)
    if img is None:
        sys.exit("make_seeds: cannot read %s" % path)
    h, w = img.shape[:2]
    return img[h // 2:h // 2 + size[1], w // 2:w // 2 + size[0]].copy()


def encode(ext, img, params=()):
    ok, buf = cv2.imencode(ext, img, list(params))
    assert ok
    return buf.tobytes()


def geotiff(src, size):
    """A size x size crop of a real GeoTIFF, with its georeference (bytes of a GTiff)."""
    mem = "/vsimem/seed.tif"
    gdal.Translate(mem, src, srcWin=[200, 200, size, size], format="GTiff")
    f = gdal.VSIFOpenL(mem, "rb")
    gdal.VSIFSeekL(f, 0, 2)
    n = gdal.VSIFTellL(f)
    gdal.VSIFSeekL(f, 0, 0)
    data = gdal.VSIFReadL(1, n, f)
    gdal.VSIFCloseL(f)
    gdal.Unlink(mem)
    return data


def write(out, target, name, data):
    os.makedirs(os.path.join(out, target), exist_ok=True)
    with open(os.path.join(out, target, name), "wb") as f:
        f.write(data)


def bundle_seeds(shared, out, targets):
    kitti = os.path.join(shared, "kitti06_stereo", "kitti06-12.png")
    sat = crop(kitti, (16, 12))
    road = np.where(cv2.cvtColor(sat, cv2.COLOR_BGR2GRAY) > 100, 255, 0).astype(np.uint8)
    road16 = (road.astype(np.uint16) * 257)
    rgba = cv2.cvtColor(sat, cv2.COLOR_BGR2BGRA)
    rgba[:3, :3, 3] = 0
    tif = geotiff(os.path.join(shared, "spacenet_vegas_img0", "RGB-PanSharpen_AOI_2_Vegas_img0.tif"), 12)
    seeds = {
        "png_png": [MAP_YAML, encode(".png", sat), encode(".png", road)],
        "jpg_png16": [MAP_YAML, encode(".jpg", sat, (cv2.IMWRITE_JPEG_QUALITY, 50)), encode(".png", road16)],
        "rgba_1bit": [MAP_YAML, encode(".png", rgba), encode(".png", road, (cv2.IMWRITE_PNG_BILEVEL, 1))],
        "geotiff": [GEO_YAML, tif, tif],
        "no_road": [MAP_YAML.replace(b"road: road.png\n", b""), encode(".png", sat)],
        "yaml_only": [MAP_YAML],
    }
    for target in targets:
        for name, parts in seeds.items():
            write(out, target, name, SEPARATOR.join(parts))


def cloud_seed(fields, width, height, point_step, row_step, data, dense=True):
    names = {"x": 0, "y": 1, "z": 2, "rgb": 3, "intensity": 4}
    b = struct.pack("<B", len(fields))
    for name, offset in fields:
        b += struct.pack("<BIBI", names[name], offset, 7, 1)   # 7 = FLOAT32, count 1
    b += struct.pack("<IIIIBB", width, height, point_step, row_step, 0, int(dense))
    return b + data


def cloud_seeds(shared, out):
    """Clouds as stereo_depth publishes them (x y z rgb float32), from the KITTI image."""
    img = crop(os.path.join(shared, "kitti06_stereo", "kitti06-12.png"), (6, 2))
    rng = np.random.default_rng(11)
    xyzrgb = b""
    for v in range(img.shape[0]):
        for u in range(img.shape[1]):
            bgr = img[v, u]
            packed = (int(bgr[2]) << 16) | (int(bgr[1]) << 8) | int(bgr[0])
            xyz = rng.uniform(-5, 20, 3).astype(np.float32)
            xyzrgb += xyz.tobytes() + struct.pack("<I", packed)
    xyzrgb4 = [("x", 0), ("y", 4), ("z", 8), ("rgb", 12)]
    write(out, "cloud_msg", "dense_rgb", cloud_seed(xyzrgb4, 12, 1, 16, 192, xyzrgb))
    write(out, "cloud_msg", "organized", cloud_seed(xyzrgb4, 6, 2, 16, 96, xyzrgb, dense=False))
    nan = struct.pack("<4f", float("nan"), float("inf"), 1.0, 0.0)
    write(out, "cloud_msg", "nan_inf", cloud_seed(xyzrgb4, 1, 1, 16, 16, nan, dense=False))
    xyz = b"".join(xyzrgb[i:i + 12] + b"\0\0\0\0" for i in range(0, len(xyzrgb), 16))
    write(out, "cloud_msg", "xyz_intensity",
          cloud_seed([("x", 0), ("y", 4), ("z", 8), ("intensity", 12)], 12, 1, 16, 192, xyz))
    write(out, "cloud_msg", "empty", cloud_seed(xyzrgb4, 0, 1, 16, 0, b""))


def image_seed(node, encoding, img):
    table = ["mono8", "rgb8", "bgr8", "bgra8", "rgba8"]
    h, w = img.shape[:2]
    step = img.strides[0]
    return struct.pack("<BBIIIB", node, table.index(encoding), w, h, step, 0) + img.tobytes()


def image_seeds(shared, out):
    left = crop(os.path.join(shared, "kitti06_stereo", "kitti06-12.png"), (8, 6))
    grey = cv2.cvtColor(left, cv2.COLOR_BGR2GRAY)
    for node, name in ((0, "stereo_depth"), (1, "visual_odometry")):
        write(out, "image_msg", name + "_mono8", image_seed(node, "mono8", grey))
        write(out, "image_msg", name + "_bgr8", image_seed(node, "bgr8", left))
        write(out, "image_msg", name + "_rgb8", image_seed(node, "rgb8", left[:, :, ::-1].copy()))
    write(out, "image_msg", "visual_odometry_bgra8",
          image_seed(1, "bgra8", cv2.cvtColor(left, cv2.COLOR_BGR2BGRA)))


def road_seeds(shared, out):
    with open(os.path.join(shared, "spacenet_vegas_img0", "AOI_2_Vegas_img0.geojson"), "rb") as f:
        full = f.read()
    write(out, "roads_geojson", "spacenet_vegas", full)
    doc = json.loads(full)
    doc["features"] = doc["features"][:2]
    write(out, "roads_geojson", "spacenet_two_features", json.dumps(doc).encode())
    with open(os.path.join(shared, "osm", "small_area.osm"), "rb") as f:
        osm = f.read()
    write(out, "roads_osm", "small_area", osm)
    # The first ways and the nodes they use: a small real extract.
    lines = osm.decode("utf-8").splitlines(keepends=True)
    head = [l for l in lines[:3] if "<node" not in l and "<way" not in l]
    nodes = [l for l in lines if l.lstrip().startswith("<node") and l.rstrip().endswith("/>")][:6]
    ids = [l.split('id="')[1].split('"')[0] for l in nodes]
    way = ['\t<way id="1" version="1">\n'] + ['\t\t<nd ref="%s"/>\n' % i for i in ids[:4]]
    way += ['\t\t<tag k="highway" v="residential"/>\n', '\t\t<tag k="lanes" v="2"/>\n', '\t</way>\n']
    write(out, "roads_osm", "six_nodes_one_way", "".join(head + nodes + way + ["</osm>\n"]).encode())


def world_seeds(out):
    for name in ("ci_small", "demo", "urban", "paper_2km"):
        with open(os.path.join(REPO, "src", "satloc", "sim", "presets", name + ".yaml"), "rb") as f:
            write(out, "world_yaml", name, f.read())
    for path in ("bench/worlds/traffic_on.yaml", "bench/worlds/traffic_off.yaml"):
        with open(os.path.join(REPO, path), "rb") as f:
            write(out, "world_yaml", os.path.basename(path), f.read())


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--shared", required=True, help="the shared real data (../shared/data)")
    ap.add_argument("--out", required=True, help="output folder (one sub-folder per target)")
    a = ap.parse_args()
    bundle_seeds(a.shared, a.out, ("map_bundle", "mapbundle_yaml"))
    cloud_seeds(a.shared, a.out)
    image_seeds(a.shared, a.out)
    road_seeds(a.shared, a.out)
    world_seeds(a.out)


if __name__ == "__main__":
    main()
