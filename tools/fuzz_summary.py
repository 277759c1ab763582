#!/usr/bin/python3
"""Sums up a tools/fuzz.sh run from libFuzzer's (and atheris') logs: per target the
executions, the seconds, the coverage (libFuzzer's last cov: and ft: figures) and the
crash inputs saved; writes them as JSON (atomically) and prints one line per target and
a summary line. Exits 1 if any target saved a crash input.

Usage: fuzz_summary.py --logs DIR --crashes DIR --out FILE TARGET...
"""
import argparse
import json
import os
import re
import subprocess
import sys
import tempfile


def parse_log(text):
    execs = re.findall(r"stat::number_of_executed_units:\s*(\d+)", text)
    cov = re.findall(r"^#(\d+)\s+\S+\s+cov: (\d+) ft: (\d+)", text, re.M)
    corpus = re.findall(r"corp: (\d+)/", text)
    last = cov[-1] if cov else (None, None, None)
    return {
        "executions": int(execs[-1]) if execs else (int(last[0]) if last[0] else 0),
        "coverage_cov": int(last[1]) if last[1] else 0,
        "coverage_ft": int(last[2]) if last[2] else 0,
        "corpus_units": int(corpus[-1]) if corpus else 0,
        "finished": "Done " in text or "DONE" in text,
    }


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--logs", required=True)
    ap.add_argument("--crashes", required=True)
    ap.add_argument("--out", required=True)
    ap.add_argument("targets", nargs="+")
    a = ap.parse_args()
    durations = {}
    with open(os.path.join(a.logs, "durations")) as f:
        for line in f:
            name, sec = line.split()
            durations[name] = int(sec)
    load = open("/proc/loadavg").read().split()[:3]
    results = {"machine_load_1_5_15": [float(x) for x in load],
               "commit": subprocess.run(["git", "rev-parse", "--short", "HEAD"], capture_output=True,
                                        text=True, cwd=os.path.dirname(os.path.abspath(__file__))).stdout.strip(),
               "targets": {}}
    for t in a.targets:
        with open(os.path.join(a.logs, "run_%s.log" % t), errors="replace") as f:
            r = parse_log(f.read())
        folder = os.path.join(a.crashes, t)
        found = sorted(n for n in os.listdir(folder) if re.match(r"(crash|leak|timeout|oom|slow-unit)-", n)) \
            if os.path.isdir(folder) else []
        r.update(seconds=durations.get(t, 0), crashes=len(found),
                 crash_inputs=[os.path.join(folder, n) for n in found])
        results["targets"][t] = r
        print("%-15s %5d s %10d execs  cov %5d ft %6d  crashes %d" % (
            t, r["seconds"], r["executions"], r["coverage_cov"], r["coverage_ft"], r["crashes"]))
    total_s = sum(r["seconds"] for r in results["targets"].values())
    total_x = sum(r["executions"] for r in results["targets"].values())
    total_c = sum(r["crashes"] for r in results["targets"].values())
    results.update(total_seconds=total_s, total_executions=total_x, total_crashes=total_c)
    os.makedirs(os.path.dirname(os.path.abspath(a.out)), exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=os.path.dirname(os.path.abspath(a.out)), suffix=".partial")
    with os.fdopen(fd, "w") as f:
        json.dump(results, f, indent=2)
        f.write("\n")
    os.replace(tmp, a.out)
    print("satloc fuzz: %d targets, %d s, %d executions, %d crash inputs (load %s); %s" % (
        len(a.targets), total_s, total_x, total_c, " ".join(load), a.out))
    return 1 if total_c else 0


if __name__ == "__main__":
    sys.exit(main())
