# Sourced by .ci/run and benchmarks/verify_search_cellb.sh: a throwaway PostgreSQL server.
# Debian's postgresql package (installed when missing, as root), a fresh cluster in a temporary
# folder listening on a Unix socket only (no TCP port to clash with), one database named
# ${PG_DB:-graspkit_test}; exports PG_URL (its URL) and stops the server and removes its folder
# when the sourcing shell exits.
pg_bin() { ls -d /usr/lib/postgresql/*/bin 2>/dev/null | sort -V | tail -n 1; }
if [ -z "$(pg_bin)" ]; then
    if [ "$(id -u)" -ne 0 ]; then
        echo ".ci/postgres.sh: PostgreSQL is not installed (apt-get install postgresql, as root)" >&2
        exit 1
    fi
    apt-get update -qq
    DEBIAN_FRONTEND=noninteractive apt-get install -y -qq postgresql >/dev/null
fi
PG_BIN=$(pg_bin)
PG_DIR=$(mktemp -d "${TMPDIR:-/tmp}/graspkit-ci-pg.XXXXXX")
if [ "$(id -u)" -eq 0 ]; then  # the server refuses to run as root
    chown postgres: "$PG_DIR"
    as_pg() { runuser -u postgres -- "$@"; }
else
    as_pg() { "$@"; }
fi
stop_pg() {
    as_pg "$PG_BIN/pg_ctl" -D "$PG_DIR/data" -m fast -w stop >/dev/null 2>&1 || true
    rm -rf "$PG_DIR"
}
trap stop_pg EXIT
as_pg "$PG_BIN/initdb" -D "$PG_DIR/data" -U postgres -A trust >/dev/null
as_pg "$PG_BIN/pg_ctl" -D "$PG_DIR/data" -l "$PG_DIR/server.log" -w \
    -o "-c listen_addresses='' -k $PG_DIR" start >/dev/null
as_pg "$PG_BIN/createdb" -h "$PG_DIR" -U postgres "${PG_DB:-graspkit_test}"
export PG_URL="postgresql://postgres@/${PG_DB:-graspkit_test}?host=$PG_DIR"
