#!/usr/bin/env bash
# A throw-away PostgreSQL cluster for the tests (issue 21): `pg-cluster.sh start DIR` makes and
# starts a cluster in DIR (as the unprivileged `postgres` user when run as root: PostgreSQL
# refuses to run as root) on a free loopback port, trust authentication, superuser `hexbench`,
# and prints its URL; `pg-cluster.sh stop DIR` stops it. Installs Debian's `postgresql` when no
# server binaries are found. DIR must not exist yet or be empty.
set -euo pipefail
cmd=${1:?start DIR | stop DIR}
dir=${2:?DIR}

pg_bin() {
    ls -d /usr/lib/postgresql/*/bin 2>/dev/null | sort -V | tail -1
}
as_owner() {
    if [ "$(id -u)" -eq 0 ]; then runuser -u postgres -- "$@"; else "$@"; fi
}

case "$cmd" in
start)
    bin=$(pg_bin)
    if [ -z "$bin" ] || [ ! -x "$bin/initdb" ]; then
        sudo=""; [ "$(id -u)" -eq 0 ] || sudo="sudo"
        $sudo apt-get update >&2 && DEBIAN_FRONTEND=noninteractive $sudo apt-get install -y postgresql >&2
        bin=$(pg_bin)
    fi
    [ -x "$bin/initdb" ] || { echo "pg-cluster.sh: no PostgreSQL server binaries after installing postgresql" >&2; exit 1; }
    mkdir -p "$dir"
    if [ "$(id -u)" -eq 0 ]; then
        id postgres >/dev/null 2>&1 || useradd --system --no-create-home postgres
        chown postgres "$dir"
    fi
    port=$(python3 -c 'import socket; s=socket.socket(); s.bind(("127.0.0.1", 0)); print(s.getsockname()[1])')
    as_owner "$bin/initdb" -D "$dir/data" -A trust -U hexbench -E UTF8 --no-sync >"$dir/initdb.log" 2>&1 \
        || { cat "$dir/initdb.log" >&2; exit 1; }
    as_owner "$bin/pg_ctl" -D "$dir/data" -l "$dir/server.log" -w \
        -o "-k $dir -p $port -c listen_addresses=127.0.0.1 -c fsync=off -c max_connections=300" start >/dev/null \
        || { cat "$dir/server.log" >&2; exit 1; }
    echo "postgres://hexbench@127.0.0.1:$port/postgres"
    ;;
stop)
    bin=$(pg_bin)
    [ -d "$dir/data" ] && as_owner "$bin/pg_ctl" -D "$dir/data" -m immediate -w stop >/dev/null 2>&1 || true
    ;;
*)
    echo "usage: pg-cluster.sh start|stop DIR" >&2; exit 2
    ;;
esac
