#!/usr/bin/env bash
# Installs the Debian packages resect needs (idempotent). Sourced by tools/run,
# tools/test and .ci/run. As root it runs apt-get; otherwise it prints the line.
set -euo pipefail

RESECT_APT_PACKAGES=(
  mesa-vulkan-drivers libvulkan1 vulkan-validationlayers   # Vulkan on the CPU (lavapipe) + validation
  libopenxr-loader1 openxr-layer-corevalidation libopenxr-utils  # OpenXR loader, layer, hello_xr
  xvfb x11-apps imagemagick xdotool                        # desktop window tests, screenshots, scripted keys
  weston                                                   # headless Wayland compositor for the Wayland window test
  python3-venv                                             # the independent mesh checker's venv
  # The PyPI gmsh wheel's libgmsh links these (readelf -d NEEDED); the vtk wheel needs libgl1 too.
  libglu1-mesa libgl1 libx11-6 libxext6 libxrender1 libxcursor1 libxfixes3 libxft2 libxinerama1
  libfontconfig1 libgomp1
)

resect_install_deps() {
  local missing=()
  for p in "${RESECT_APT_PACKAGES[@]}"; do
    dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
  done
  if [ ${#missing[@]} -eq 0 ]; then
    return 0
  fi
  if [ "$(id -u)" -eq 0 ]; then
    echo "installing: ${missing[*]}" >&2
    export DEBIAN_FRONTEND=noninteractive
    apt-get update -qq
    apt-get install -y -qq --no-install-recommends "${missing[@]}" >/dev/null
  else
    echo "missing Debian packages; run:  sudo apt-get install -y ${missing[*]}" >&2
    return 1
  fi
}

# Python venv with tools/requirements-peer.txt (numpy, meshio, vtk, gmsh) for
# tools/check_partition.py (the independent checker), tools/check_formats.py (the
# cross-tool file check) and tools/make_liver_sample.py.
resect_peer_venv() {
  local venv="${RESECT_VENV:-$HOME/.cache/resect/venv}"
  local req
  req="$(dirname "${BASH_SOURCE[0]}")/requirements-peer.txt"
  if [ ! -x "$venv/bin/python" ] || ! "$venv/bin/python" -c "import numpy, meshio, vtk, gmsh" 2>/dev/null; then
    python3 -m venv "$venv"
    "$venv/bin/pip" install -q -r "$req" >&2
  fi
  echo "$venv/bin/python"
}

resect_need_cargo() {
  if ! command -v cargo >/dev/null 2>&1; then
    echo "cargo not found: install Rust with rustup (https://rustup.rs) or 'apt-get install cargo'" >&2
    return 1
  fi
}
