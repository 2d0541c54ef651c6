#!/usr/bin/env bash
# The whole test suite: lint, then pytest on SQLite and PostgreSQL, browser included.
set -uo pipefail
cd "$(dirname "$0")/.."
VENV=${VENV:-.venv}
export SHM_TEST_POSTGRES_URL=${SHM_TEST_POSTGRES_URL:-postgresql+psycopg://postgres@127.0.0.1:5432/test}
"$VENV/bin/ruff" check model service tests bench || exit 1
"$VENV/bin/python" -m pytest "$@"
rc=$?
# pytest's 5 means "no tests collected": that is a failure here too.
exit $rc
