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
  libeigen3-dev liborocos-kdl-dev liburdfdom-dev libyaml-cpp-dev libsocketcan-dev
  googletest libgtest-dev libgmock-dev libbenchmark-dev libcli11-dev libfmt-dev
  # CAN tools and the VM that gives this kernel-less machine a real SocketCAN
  can-utils iproute2 qemu-system-x86 busybox-static cpio xz-utils
  # scripts, cross-checks and plots (Debian's /usr/bin/python3)
  python3 python3-can python3-matplotlib python3-numpy python3-scipy python3-canmatrix
  python3-yaml rt-tests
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
