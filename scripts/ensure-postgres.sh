#!/usr/bin/env bash
# PostgreSQL for the test suite: 127.0.0.1:5432, trust auth on loopback, database `test`.
# Nothing to do when it answers already (this machine kind). Otherwise, as root, install
# Debian's postgresql and start it; not root: say so (the PostgreSQL half of the suite is
# then skipped locally and FAILS in CI, where CI=true).
set -euo pipefail
ready() { command -v pg_isready >/dev/null 2>&1 && pg_isready -q -h 127.0.0.1 -p 5432; }
has_test_db() {
  psql -h 127.0.0.1 -U postgres -d test -tAc "SELECT 1" >/dev/null 2>&1
}
if ready && has_test_db; then exit 0; fi
if [ "$(id -u)" != "0" ]; then
  echo "PostgreSQL (db 'test', user postgres, trust) not reachable at 127.0.0.1:5432 and not root:" \
       "the PostgreSQL tests will be skipped (and fail in CI)" >&2
  exit 0
fi
export DEBIAN_FRONTEND=noninteractive
if ! command -v pg_ctlcluster >/dev/null 2>&1; then
  apt-get update -qq >/dev/null
  apt-get install -y -qq postgresql >/dev/null
fi
if ! ready; then
  ver=$(ls /etc/postgresql | sort -V | tail -1)
  hba=/etc/postgresql/$ver/main/pg_hba.conf
  # trust on loopback only (a test database)
  sed -i -E 's#^(host[[:space:]]+all[[:space:]]+all[[:space:]]+127\.0\.0\.1/32[[:space:]]+)[^[:space:]]+#\1trust#' "$hba"
  pg_ctlcluster "$ver" main start || service postgresql start
  for _ in $(seq 30); do ready && break; sleep 1; done
fi
if ! has_test_db; then
  su postgres -c "createdb -h 127.0.0.1 test" || su postgres -c "createdb test"
fi
has_test_db
