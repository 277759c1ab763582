#!/usr/bin/env bash
# make bench (DESIGN §9): runs every executable bench/*.sh from the repository root with
# build/env.sh sourced; each writes its JSON under results/bench/. Ends with the files.
set -euo pipefail
repo=$(cd "$(dirname "$0")/.." && pwd)
cd "$repo"
set +u  # the ROS setup scripts read unset variables
# shellcheck disable=SC1091
source build/env.sh
set -u
status=0
for b in bench/*.sh; do
  [ -x "$b" ] || continue
  echo "== $b"
  nice -n 10 "$b" || { echo "make bench: $b FAILED" >&2; status=1; }
done
for f in results/bench/*.json; do
  [ -e "$f" ] && echo "$f: $(tr -d ' \n' < "$f" | cut -c1-400)"
done
exit $status
