#!/usr/bin/env bash
# Creates a Python venv with the `evo` trajectory evaluation package, for the evaluate
# tool's cross-check test (test/python/test_eval_evo.py, which reads the venv's path from
# SATLOC_EVO_VENV).
#
# Usage: tools/evo_venv.sh [VENV_DIR]      (default: <repo>/build/venv-evo)
#
# The venv uses --system-site-packages so that Debian's numpy, scipy and matplotlib
# serve evo and pip installs only what is missing. Idempotent: when the venv already
# runs evo it prints nothing and exits 0. If evo cannot be installed it says why and
# exits 1.
set -euo pipefail
repo=$(cd "$(dirname "$0")/.." && pwd)
venv=${1:-$repo/build/venv-evo}
py=/usr/bin/python3

evo_works() {
  [ -x "$venv/bin/python" ] && [ -x "$venv/bin/evo_ape" ] &&
    "$venv/bin/python" -c 'import evo.core.metrics, evo.tools.file_interface' >/dev/null 2>&1
}

evo_works && exit 0

if ! "$py" -c 'import venv, ensurepip' >/dev/null 2>&1; then
  echo "evo_venv: error: $py cannot make venvs with pip (install the Debian package python3-venv)" >&2
  exit 1
fi

log=$(mktemp)
trap 'rm -f "$log"' EXIT
echo "evo_venv: creating $venv with evo (a minute or two) ..."
mkdir -p "$(dirname "$venv")"
if ! "$py" -m venv --system-site-packages "$venv" >"$log" 2>&1; then
  echo "evo_venv: error: could not create the venv $venv:" >&2
  tail -n 20 "$log" >&2
  exit 1
fi
# PYENV_VERSION is irrelevant inside the venv; the pip of the venv itself is used.
if ! "$venv/bin/python" -m pip install --quiet --disable-pip-version-check "evo<2" >"$log" 2>&1; then
  echo "evo_venv: error: 'pip install evo' failed in $venv:" >&2
  tail -n 20 "$log" >&2
  exit 1
fi
if ! evo_works; then
  echo "evo_venv: error: evo was installed in $venv but does not import or has no evo_ape" >&2
  "$venv/bin/python" -c 'import evo.core.metrics' 2>&1 | tail -n 5 >&2 || true
  exit 1
fi
echo "evo_venv: ready: $venv"
