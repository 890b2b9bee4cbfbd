#!/usr/bin/env bash
# The one test command (README "Run the tests"): formatting, lints, the binary, every test.
# It installs what a test needs and is missing, so that no test skips because a tool is absent.
set -euo pipefail
cd "$(dirname "$0")/.."

# pip into this Python; on a Debian-like system Python that refuses (PEP 668, "externally
# managed"), into the user's site instead.
pip_install() {
    if ! python3 -m pip --version >/dev/null 2>&1; then
        sudo=""; [ "$(id -u)" -eq 0 ] || sudo="sudo"
        $sudo apt-get update && $sudo apt-get install -y python3-pip
    fi
    python3 -m pip install --quiet "$@" 2>/dev/null \
        || python3 -m pip install --quiet --user --break-system-packages "$@"
}
# pyuff: the third-party UFF58 reader the service's export test reads its files back with.
python3 -c 'import pyuff' 2>/dev/null || pip_install pyuff
export HEXBENCH_REQUIRE_PYUFF=1
# junitparser: the JUnit XML reader the regress CLI test reads `--junit` files back with.
python3 -c 'import junitparser' 2>/dev/null || pip_install junitparser
export HEXBENCH_REQUIRE_JUNITPARSER=1
# The contract tools (tests/e2e/contract.rs): the OpenAPI validator, the client generator, the
# Prometheus parser and schemathesis.
python3 -c 'import openapi_spec_validator, openapi_python_client, prometheus_client, schemathesis' 2>/dev/null \
    || pip_install openapi-spec-validator openapi-python-client prometheus-client schemathesis
export HEXBENCH_REQUIRE_CONTRACT_TOOLS=1
# Headless Chromium and chromedriver: the dashboard's browser test (tests/browser) drives them.
if [ ! -x /usr/bin/chromium ] || [ ! -x /usr/bin/chromedriver ]; then
    sudo=""; [ "$(id -u)" -eq 0 ] || sudo="sudo"
    $sudo apt-get update && $sudo apt-get install -y chromium chromium-driver
fi
# pdftotext and pdfinfo (poppler-utils): the browser test reads the printed run report with them.
if ! command -v pdftotext >/dev/null || ! command -v pdfinfo >/dev/null; then
    sudo=""; [ "$(id -u)" -eq 0 ] || sudo="sudo"
    $sudo apt-get update && $sudo apt-get install -y poppler-utils
fi

cargo fmt --all -- --check
cargo clippy --workspace --all-targets -- -D warnings
# hexbench-core builds without std (a controller's firmware runs it): no dependency may bring
# std in, and where the Cortex-M3 target is installed it must build for it (CI never fetches it).
cargo build -p hexbench-core --no-default-features
if cargo tree -p hexbench-core --no-default-features -e normal,features,no-proc-macro | grep -q 'feature "std"'; then
    echo "hexbench-core without its std feature still pulls in std:" >&2
    cargo tree -p hexbench-core --no-default-features -e normal,features,no-proc-macro | grep -B4 'feature "std"' >&2
    exit 1
fi
if rustup target list --installed 2>/dev/null | grep -qx thumbv7m-none-eabi; then
    cargo build -p hexbench-core --no-default-features --target thumbv7m-none-eabi
fi
# PostgreSQL (issue 21): a throw-away cluster in a temp folder, as an unprivileged user, on a
# free port (scripts/pg-cluster.sh installs Debian's `postgresql` where it is missing), stopped at
# exit. Its URL is HEXBENCH_TEST_PG; the tests that need it fail without it, never skip.
pg_dir=$(mktemp -d /tmp/hexbench-pg.XXXXXX)
chmod 755 "$pg_dir" # the cluster's user reaches its folder inside
trap 'scripts/pg-cluster.sh stop "$pg_dir"; rm -rf "$pg_dir"' EXIT
HEXBENCH_TEST_PG=$(scripts/pg-cluster.sh start "$pg_dir/cluster")
export HEXBENCH_TEST_PG
PATH="$(ls -d /usr/lib/postgresql/*/bin | sort -V | tail -1):$PATH"
export PATH
# The end-to-end tests run the real binary: build it first, with the tests, in one build (the
# binary alone would resolve the dependencies' features without the dev-dependencies, and the
# test build would then compile about 60 crates again: 7-8 min of a 2-core CI machine).
cargo build --workspace --bins --tests --examples
cargo test --workspace
# The e2e suite again on PostgreSQL, each test on its own fresh database (CREATE DATABASE). The
# full-disk test is about the SQLite file on a full file system, so it runs on SQLite only;
# schemathesis runs fewer examples here (the API is the same, only the store differs); the
# three-worker, store-copy, lease and event tests are on PostgreSQL in the first pass already. `--workspace`,
# as above: the same features, so nothing is compiled again.
pg_t0=$(date +%s)
HEXBENCH_TEST_STORE=postgres HEXBENCH_SCHEMATHESIS_EXAMPLES=${HEXBENCH_PG_SCHEMATHESIS_EXAMPLES:-3} \
    cargo test --workspace --test e2e -- --skip a_full_disk_fails_the_job --skip three_workers_share --skip store_copy_moves --skip a_lost_lease --skip an_api_only --skip a_regressions_cases_spread --skip a_studys_draws_spread
echo "e2e on PostgreSQL: $(( $(date +%s) - pg_t0 )) s"
# The catalog of known faults (issue 8): every case must pass on 3 seeds (its own and two
# derived from it, issue 24); JUnit XML for CI systems.
./target/debug/hexbench regress tests/faults --seeds 3 --junit target/regress-junit.xml
