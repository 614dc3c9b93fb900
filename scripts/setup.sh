#!/usr/bin/env bash
# Installs everything ilcan needs to build, test and run, from Debian 12's archive only.
# Idempotent: packages already present are left alone; runs apt-get update only when
# something is missing. Run as root (or with sudo).
set -euo pipefail

packages=(
  # build
  build-essential cmake ninja-build pkg-config git clang clang-format clang-tidy
  libclang-rt-14-dev
  # libraries
  libeigen3-dev liborocos-kdl-dev liburdfdom-dev libyaml-cpp-dev libsocketcan-dev zlib1g-dev
  googletest libgtest-dev libgmock-dev libbenchmark-dev libcli11-dev libfmt-dev
  # CAN tools and the VM that gives this kernel-less machine a real SocketCAN
  can-utils iproute2 qemu-system-x86 busybox-static cpio xz-utils
  # scripts, cross-checks and plots (Debian's /usr/bin/python3)
  python3 python3-can python3-matplotlib python3-numpy python3-scipy python3-canmatrix
  python3-yaml rt-tests
  # the headless browser that opens `ilcan trace report`'s HTML page in its test
  chromium
  # the independent CANopen stack of the conformance tests (node-canopen, below)
  nodejs
)

missing=()
for p in "${packages[@]}"; do
  if ! dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed"; then
    missing+=("$p")
  fi
done

if ((${#missing[@]})); then
  echo "setup: installing ${#missing[@]} package(s): ${missing[*]}"
  sudo_cmd=()
  [[ $(id -u) -eq 0 ]] || sudo_cmd=(sudo)
  export DEBIAN_FRONTEND=noninteractive
  "${sudo_cmd[@]}" apt-get update -qq
  "${sudo_cmd[@]}" apt-get install -y -qq --no-install-recommends "${missing[@]}" >/dev/null
else
  echo "setup: all ${#packages[@]} packages present"
fi

# npm: Debian's package, unless the nodejs present brings its own (NodeSource's does, and
# conflicts with Debian's npm).
if ! command -v npm >/dev/null; then
  echo "setup: installing npm"
  sudo_cmd=()
  [[ $(id -u) -eq 0 ]] || sudo_cmd=(sudo)
  DEBIAN_FRONTEND=noninteractive "${sudo_cmd[@]}" apt-get install -y -qq --no-install-recommends \
    npm >/dev/null
fi

# node-canopen (npm `canopen`, an independent CiA 301 stack) for tests/conformance: installed
# exactly as tests/conformance/package-lock.json pins it, into a cache outside the repository
# (ILCAN_NODE_CACHE, default ${XDG_CACHE_HOME:-$HOME/.cache}/ilcan-node); the tests look there.
# Install scripts are not run: the one native add-on (node-crc, for SDO block CRCs) is unused.
src_dir=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
node_cache=${ILCAN_NODE_CACHE:-${XDG_CACHE_HOME:-${HOME:-/tmp}/.cache}/ilcan-node}
lock=$src_dir/tests/conformance/package-lock.json
if [[ -d $node_cache/node_modules/canopen ]] && cmp -s "$lock" "$node_cache/package-lock.json"; then
  echo "setup: node-canopen present in $node_cache"
else
  echo "setup: installing node-canopen into $node_cache"
  mkdir -p "$node_cache"
  cp "$src_dir/tests/conformance/package.json" "$lock" "$node_cache/"
  (cd "$node_cache" && npm ci --ignore-scripts --no-audit --no-fund --loglevel=error)
fi
