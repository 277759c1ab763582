#!/usr/bin/python3
"""atheris harness of one Python target of test/fuzz/py_targets.py.

Usage (in the venv of tools/fuzz.sh): fuzz_python.py TARGET [libFuzzer options] [CORPUS...]
The target's documented error is the parser's answer to bad input; any other exception,
a crash or a hang is a finding (atheris saves the input as crash-*/timeout-*).
"""
import os
import sys
import tempfile

import atheris

with atheris.instrument_imports():
    import py_targets  # noqa: E402  (instrumented: satloc.roads, mapbundle, sim.config)


def main():
    if len(sys.argv) < 2 or sys.argv[1] not in py_targets.TARGETS:
        sys.exit("usage: fuzz_python.py {%s} [libFuzzer options]" % ",".join(py_targets.TARGETS))
    name = sys.argv.pop(1)
    target, error = py_targets.TARGETS[name], py_targets.ERRORS[name]
    work = tempfile.mkdtemp(prefix="satloc_fuzz_%s." % name)

    def one_input(data):
        try:
            target(data, work)
        except error:
            pass

    atheris.Setup(sys.argv, one_input)
    atheris.Fuzz()


if __name__ == "__main__":
    sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
    main()
