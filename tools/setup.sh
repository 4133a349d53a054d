#!/usr/bin/env bash
# Set up what faced needs: `tools/setup.sh run` (the daemon) or `tools/setup.sh test`
# (the daemon plus everything the test suite needs).  Skips what is already installed.
set -euo pipefail
cd "$(dirname "$0")/.."
what="${1:-run}"
VENV=.venv
PY="${PYTHON:-python3}"

if [ ! -x "$VENV/bin/python" ]; then
  echo "setup: creating $VENV"
  "$PY" -m venv "$VENV"
fi

# --- Debian packages -----------------------------------------------------------------
apt_files=(requirements/apt/run-*.txt)
[ "$what" = test ] && apt_files=(requirements/apt/*.txt)
missing=()
for f in "${apt_files[@]}"; do
  [ -f "$f" ] || continue
  while read -r pkg _; do
    case "$pkg" in ''|'#'*) continue ;; esac
    if ! dpkg-query -W -f='${Status}' "$pkg" 2>/dev/null | grep -q "install ok installed"; then
      missing+=("$pkg")
    fi
  done < "$f"
done
if [ ${#missing[@]} -gt 0 ]; then
  echo "setup: apt-get install ${missing[*]}"
  if [ "$(id -u)" != 0 ]; then SUDO=sudo; else SUDO=; fi
  $SUDO apt-get update -qq
  DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq --no-install-recommends "${missing[@]}" >/dev/null
fi

# --- npm (before pip: building faced vendors three.js from clients/web) ----------------
if [ "$what" = test ] || [ "$what" = run ]; then
  for pj in clients/*/package.json; do
    [ -f "$pj" ] || continue
    d=$(dirname "$pj")
    if [ ! -d "$d/node_modules" ] || [ "$pj" -nt "$d/node_modules" ]; then
      echo "setup: npm install in $d"
      if [ -f "$d/package-lock.json" ]; then (cd "$d" && npm ci --silent --no-audit --no-fund);
      else (cd "$d" && npm install --silent --no-audit --no-fund); fi
      touch "$d/node_modules"
    fi
  done
fi
# --- pip ---------------------------------------------------------------------------------
req=()
nodeps=()
for f in requirements/*.txt; do
  base=$(basename "$f")
  case "$base" in
    nodeps-*) [ "$what" = test ] && nodeps+=("$f") ;;
    test*) [ "$what" = test ] && req+=(-r "$f") ;;
    *) req+=(-r "$f") ;;
  esac
done
stamp="$VENV/.faced-setup-$what"
sum=$(cat pyproject.toml requirements/*.txt | sha256sum | cut -c1-16)
if [ ! -f "$stamp" ] || [ "$(cat "$stamp")" != "$sum" ]; then
  echo "setup: pip install (${what})"
  "$VENV/bin/python" -m pip install -q --disable-pip-version-check "${req[@]}"
  "$VENV/bin/python" -m pip install -q --disable-pip-version-check --no-deps -e .
  for f in "${nodeps[@]}"; do
    "$VENV/bin/python" -m pip install -q --disable-pip-version-check --no-deps -r "$f"
  done
  echo "$sum" > "$stamp"
fi

