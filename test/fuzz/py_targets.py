"""The Python fuzzing targets: each writes one input to files in a work folder and calls
the parser as the tools do. The only exception a target may raise is the parser's
documented error type (ERRORS); anything else is a finding.

Shared by the atheris harness (test/fuzz/fuzz_python.py) and the regression replay
(test/python/test_fuzz_regressions.py).
"""
import os

from satloc import mapbundle, roads
from satloc.sim import config

SEPARATOR = b"\n#--satloc-fuzz-file--#\n"   # as test/fuzz/fuzz_inputs.h
MAX_SIDE = 4096                              # as kMapBundleMaxSide there


def _write(path, data):
    with open(path, "wb") as f:
        f.write(data)
    return path


def roads_geojson(data, work):
    return roads.read_roads(_write(os.path.join(work, "roads.geojson"), data))


def roads_osm(data, work):
    return roads.read_roads(_write(os.path.join(work, "roads.osm"), data))


def mapbundle_yaml(data, work):
    parts = data.split(SEPARATOR, 2)
    for name, part in zip(("map.yaml", "satellite.png", "road.png"), parts + [None] * 3):
        path = os.path.join(work, name)
        if part is None:
            if os.path.exists(path):
                os.remove(path)
        else:
            _write(path, part)
    return mapbundle.load_bundle(work, max_side=MAX_SIDE)


def world_yaml(data, work):
    return config.load_world(_write(os.path.join(work, "world.yaml"), data))


TARGETS = {"roads_geojson": roads_geojson, "roads_osm": roads_osm,
           "mapbundle_yaml": mapbundle_yaml, "world_yaml": world_yaml}
ERRORS = {"roads_geojson": roads.RoadsError, "roads_osm": roads.RoadsError,
          "mapbundle_yaml": mapbundle.BundleError, "world_yaml": config.WorldError}
