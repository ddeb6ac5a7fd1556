#!/usr/bin/env bash
# Sets up wgpu-csm on this machine, idempotently and quickly when already done:
#   - a virtual environment in .venv with the package installed (editable; --test adds the test extra,
#     --bench the benchmark extra, --jupyter the notebook viewer's (jupyter_rfb, ipywidgets), --window the desktop
#     viewer's (glfw, imgui-bundle)),
#   - Mesa's Vulkan driver (lavapipe) through apt when no Vulkan adapter is found and apt is available.
# Usage: bash scripts/setup.sh [--test] [--bench] [--jupyter] [--window]
set -euo pipefail
cd "$(dirname "$0")/.."

extras=""
for arg in "$@"; do
  case "$arg" in
    --test) extras="${extras:+$extras,}test" ;;
    --bench) extras="${extras:+$extras,}bench" ;;
    --jupyter) extras="${extras:+$extras,}jupyter" ;;
    --window) extras="${extras:+$extras,}window" ;;
    *) echo "setup.sh: unknown option $arg (use --test, --bench, --jupyter and/or --window)" >&2; exit 2 ;;
  esac
done

PY=${PYTHON:-python3}
as_root() { if [ "$(id -u)" = 0 ]; then "$@"; elif command -v sudo >/dev/null; then sudo "$@"; else return 1; fi; }
apt_install() {
  command -v apt-get >/dev/null || return 1
  as_root env DEBIAN_FRONTEND=noninteractive apt-get update -qq >/dev/null &&
    as_root env DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends "$@" >/dev/null
}

# 1. Virtual environment (Debian's own python3 needs python3-venv for this).
if [ ! -x .venv/bin/python ]; then
  if ! "$PY" -m venv .venv 2>/dev/null; then
    rm -rf .venv
    echo "setup: installing python3-venv" >&2
    apt_install python3-venv || { echo "setup: '$PY -m venv' failed; install the venv module" >&2; exit 1; }
    "$PY" -m venv .venv
  fi
fi

# 2. The package, reinstalled only when pyproject.toml changed or an extra is asked for that is not installed.
stamp=".venv/.wgpu-csm-installed"
hash="$(sha1sum < pyproject.toml | cut -c1-16)"
have_hash="" have_extras=""
if [ -f "$stamp" ]; then read -r have_hash have_extras < "$stamp" || true; fi
have_extras="${have_extras//[\[\]]/}"  # stamps of older set-ups wrote "[extras]"
# Whether every requirement of extra $1 in pyproject.toml is already installed (e.g. --jupyter after --test, whose
# extra holds jupyter's packages): no reinstall then. Any doubt (no tomllib, an unknown marker) answers no.
extra_installed() {
  .venv/bin/python - "$1" 2>/dev/null <<'PY'
import importlib.metadata as md, sys, tomllib
from packaging.requirements import Requirement


def met(text, extra=""):  # the requirement and, for "pkg[extra]", what that extra of pkg requires
    req = Requirement(text)
    if req.marker is not None and not req.marker.evaluate({"extra": extra}):
        return True
    if md.version(req.name) not in req.specifier:
        return False
    return all(met(sub, e) for e in req.extras for sub in md.requires(req.name) or ()
               if Requirement(sub).marker is not None and "extra" in str(Requirement(sub).marker))


extras = tomllib.load(open("pyproject.toml", "rb"))["project"]["optional-dependencies"]
sys.exit(0 if all(met(text) for text in extras[sys.argv[1]]) else 1)
PY
}
missing=0
[ "$have_hash" = "$hash" ] || missing=1
for e in ${extras//,/ }; do
  if [[ ",$have_extras," != *",$e,"* ]]; then
    if [ "$missing" = 0 ] && extra_installed "$e"; then
      have_extras="${have_extras:+$have_extras,}$e"  # recorded, so the next run need not look again
      echo "$have_hash $have_extras" > "$stamp"
    else
      missing=1
    fi
  fi
done
if [ "$missing" = 1 ]; then
  [ "$have_hash" = "$hash" ] && extras="$(printf '%s\n' ${have_extras//,/ } ${extras//,/ } | sort -u | paste -sd, -)"
  echo "setup: installing wgpu-csm${extras:+ [$extras]} into .venv" >&2
  .venv/bin/python -m pip install -q --disable-pip-version-check --upgrade pip >/dev/null
  .venv/bin/python -m pip install -q --disable-pip-version-check -e ".${extras:+[$extras]}"
  echo "$hash $extras" > "$stamp"
fi

# 3. A Vulkan adapter; lavapipe from apt when there is none.
probe() { .venv/bin/python -c "from wgpu_csm.gpu.device import get_context; print(get_context().summary())" 2>/dev/null; }
if ! adapter=$(probe); then
  echo "setup: no Vulkan adapter found; installing Mesa's Vulkan driver (mesa-vulkan-drivers)" >&2
  if apt_install mesa-vulkan-drivers libvulkan1 && adapter=$(probe); then :; else
    echo "setup: still no Vulkan adapter. Install a Vulkan driver (Debian/Ubuntu: apt-get install mesa-vulkan-drivers)." >&2
    exit 1
  fi
fi
# 4. With --test: Chromium for the notebook-in-a-browser test (Debian's package; Playwright drives it) and Xvfb for
#    the desktop-window test. A machine that cannot install them still runs every other test; those then skip
#    and say why.
if [[ ",$extras," == *",test,"* ]]; then
  need=()
  command -v chromium >/dev/null || command -v chromium-browser >/dev/null || need+=(chromium)
  command -v Xvfb >/dev/null || need+=(xvfb xauth)
  if [ ${#need[@]} -gt 0 ]; then
    echo "setup: installing ${need[*]} for the browser and window tests" >&2
    apt_install "${need[@]}" || echo "setup: could not install ${need[*]}; the tests that need them will skip" >&2
  fi
fi
echo "setup: ready (adapter: $adapter)" >&2
