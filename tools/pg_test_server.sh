#!/usr/bin/env bash
# A throwaway PostgreSQL server for truss-store's tests and `truss bench store --postgres`:
#   tools/pg_test_server.sh start [PORT]   initdb into a new temporary folder, listen on 127.0.0.1:PORT
#                                          (default 55432) and a Unix socket in that folder; prints the
#                                          folder and the URL, e.g. `/tmp/truss-pg.x postgres://truss@127.0.0.1:55432/postgres`
#   tools/pg_test_server.sh stop DIR       stop that server and remove its folder
# Debian's binaries (/usr/lib/postgresql/N/bin; `apt-get install postgresql`), or PG_BIN. As root, the
# server runs as the `postgres` user (initdb refuses root). Trust authentication: loopback only.
set -euo pipefail

BIN=${PG_BIN:-$(ls -d /usr/lib/postgresql/*/bin 2>/dev/null | sort -V | tail -n 1 || true)}
if [ -z "$BIN" ] || [ ! -x "$BIN/initdb" ]; then
    echo "no PostgreSQL binaries (install Debian's postgresql, or set PG_BIN)" >&2
    exit 1
fi
AS=()
if [ "$(id -u)" = 0 ]; then
    AS=(runuser -u postgres --)
fi

case "${1:-}" in
start)
    PORT=${2:-55432}
    DIR=$(mktemp -d /tmp/truss-pg.XXXXXX)
    chmod 755 "$DIR"
    [ "$(id -u)" = 0 ] && chown postgres "$DIR"
    "${AS[@]}" "$BIN/initdb" -D "$DIR/data" -U truss --auth=trust -E UTF8 --locale=C.UTF-8 >"$DIR/initdb.log" 2>&1 \
        || { cat "$DIR/initdb.log" >&2; exit 1; }
    "${AS[@]}" "$BIN/pg_ctl" -D "$DIR/data" -l "$DIR/server.log" -w -t 60 \
        -o "-c listen_addresses=127.0.0.1 -p $PORT -k $DIR -c max_connections=100" start >/dev/null \
        || { cat "$DIR/server.log" >&2; exit 1; }
    echo "$DIR postgres://truss@127.0.0.1:$PORT/postgres"
    ;;
stop)
    DIR=${2:?usage: $0 stop DIR}
    "${AS[@]}" "$BIN/pg_ctl" -D "$DIR/data" -m fast -w stop >/dev/null || true
    rm -rf "$DIR"
    ;;
*)
    echo "usage: $0 start [PORT] | stop DIR" >&2
    exit 2
    ;;
esac
