#!/usr/bin/env bash
# Every benchmark in bench/ (plain scripts printing tables; figures go to docs/benchmarks.md).
set -uo pipefail
cd "$(dirname "$0")/.."
VENV=${VENV:-.venv}
rc=0
for b in bench/bench_*.py; do
  echo "== $b"
  "$VENV/bin/python" "$b" || rc=1
done
exit $rc
