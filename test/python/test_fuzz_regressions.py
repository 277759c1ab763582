"""Replays the Python fuzzing targets' inputs (test/fuzz/py_targets.py): every saved crash
input of test/fuzz/regressions/<target>/ must give the parser's documented error with a
message naming the file (or load, for the few listed in ACCEPTED), and every seed (real data, test/fuzz/make_seeds.py) must load or
give that error; any other exception fails the test."""
import os
import subprocess
import sys

import pytest

HERE = os.path.dirname(os.path.abspath(__file__))
REPO = os.path.abspath(os.path.join(HERE, os.pardir, os.pardir))
FUZZ = os.path.join(REPO, "test", "fuzz")
SHARED = os.environ.get("SATLOC_SHARED_DATA", os.path.join(REPO, os.pardir, "shared", "data"))
sys.path.insert(0, FUZZ)

import py_targets  # noqa: E402

# Regression inputs that are valid once fixed: their crash was on input that should load.
ACCEPTED = {
    "lanes_infinity_overflow": "lanes: inf is ignored like any other unreadable lanes tag",
}
# Seeds that must load: the real files are valid (a fix must not refuse them).
MUST_LOAD = {"roads_geojson": 2, "roads_osm": 2, "mapbundle_yaml": 5, "world_yaml": 6}


def inputs(folder):
    return sorted(os.path.join(folder, n) for n in os.listdir(folder)) if os.path.isdir(folder) else []


def run(target, path, work):
    """'ok', or the documented error's message; another exception propagates."""
    with open(path, "rb") as f:
        data = f.read()
    try:
        py_targets.TARGETS[target](data, str(work))
        return "ok"
    except py_targets.ERRORS[target] as e:
        return "error: %s" % e


@pytest.fixture(scope="module")
def seeds(tmp_path_factory):
    out = tmp_path_factory.mktemp("fuzz_seeds")
    subprocess.run(["/usr/bin/python3", os.path.join(FUZZ, "make_seeds.py"), "--shared", SHARED,
                    "--out", str(out)], check=True)
    return out


@pytest.mark.parametrize("target", sorted(py_targets.TARGETS))
def test_regressions_give_the_documented_error(target, tmp_path):
    files = inputs(os.path.join(FUZZ, "regressions", target))
    assert files, "no regression inputs for %s" % target
    for path in files:
        outcome = run(target, path, tmp_path)
        if os.path.basename(path) in ACCEPTED:
            assert outcome == "ok", "%s: %s" % (path, outcome)
            continue
        assert outcome.startswith("error: "), "%s was accepted; it must be refused" % path
        assert str(tmp_path) in outcome, "%s: the error does not name the file: %s" % (path, outcome)


@pytest.mark.parametrize("target", sorted(py_targets.TARGETS))
def test_seeds_load_or_give_the_documented_error(target, seeds, tmp_path):
    files = inputs(os.path.join(str(seeds), target))
    assert files, "no seeds for %s" % target
    outcomes = [run(target, path, tmp_path) for path in files]
    loaded = sum(o == "ok" for o in outcomes)
    assert loaded >= MUST_LOAD[target], list(zip(files, outcomes))
