#!/usr/bin/env bash
# Browser tests of `relight studio`: installs what they need (Debian's chromium, playwright-core
# from npm; no browser download), builds nothing, runs tests/browser/studio.test.mjs against the
# binary given as $1 (default target/debug/relight).
#   bash tests/browser/run.sh [path/to/relight]
set -euo pipefail
here="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
root="$(cd "$here/../.." && pwd)"
bin="${1:-$root/target/debug/relight}"
case "$bin" in /*) ;; *) bin="$PWD/$bin" ;; esac
if [ ! -x "$bin" ]; then
  echo "tests/browser: no relight binary at $bin (build it first: cargo build -p relight-cli)" >&2
  exit 1
fi
if [ ! -x /usr/bin/chromium ]; then
  echo "tests/browser: installing chromium (Debian)" >&2
  export DEBIAN_FRONTEND=noninteractive
  apt-get update -qq >/dev/null
  apt-get install -y -qq chromium >/dev/null
fi
if ! command -v node >/dev/null; then
  echo "tests/browser: installing nodejs and npm (Debian)" >&2
  export DEBIAN_FRONTEND=noninteractive
  apt-get update -qq >/dev/null
  apt-get install -y -qq nodejs npm >/dev/null
fi
cd "$here"
if [ ! -d node_modules/playwright-core ]; then
  npm ci --no-audit --no-fund --loglevel=error
fi
exec node studio.test.mjs "$bin"
