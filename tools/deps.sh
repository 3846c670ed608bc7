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

# Python venv with tools/requirements-peer.txt (numpy, meshio, vtk, gmsh, pynrrd)
# for tools/check_partition.py (the independent checker), tools/check_formats.py
# (the cross-tool file check), tools/check_exports.py and tools/make_liver_sample.py.
resect_peer_venv() {
  local venv="${RESECT_VENV:-$HOME/.cache/resect/venv}"
  local req
  req="$(dirname "${BASH_SOURCE[0]}")/requirements-peer.txt"
  if [ ! -x "$venv/bin/python" ] || ! "$venv/bin/python" -c "import numpy, meshio, vtk, gmsh, nrrd" 2>/dev/null; then
    python3 -m venv "$venv"
    "$venv/bin/pip" install -q -r "$req" >&2
  fi
  echo "$venv/bin/python"
}

# The Khronos glTF validator (npm gltf-validator, one package without dependencies)
# under ~/.cache/resect/node for tools/check_gltf.cjs; Node.js and npm from Debian
# when missing. Prints the npm prefix to give as RESECT_GLTF_VALIDATOR.
RESECT_GLTF_VALIDATOR_VERSION=2.0.0-dev.3.10
resect_gltf_validator() {
  local prefix="${RESECT_NODE_PREFIX:-$HOME/.cache/resect/node}"
  if ! command -v node >/dev/null 2>&1 || ! command -v npm >/dev/null 2>&1; then
    if [ "$(id -u)" -ne 0 ]; then
      echo "Node.js and npm are missing; run:  sudo apt-get install -y nodejs npm" >&2
      return 1
    fi
    echo "installing: nodejs npm" >&2
    DEBIAN_FRONTEND=noninteractive apt-get update -qq
    DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends nodejs npm >/dev/null
  fi
  local pkg="$prefix/node_modules/gltf-validator/package.json"
  if ! grep -q "\"version\": \"$RESECT_GLTF_VALIDATOR_VERSION\"" "$pkg" 2>/dev/null; then
    mkdir -p "$prefix"
    npm install --silent --no-audit --no-fund --prefix "$prefix" \
      "gltf-validator@$RESECT_GLTF_VALIDATOR_VERSION" >&2
  fi
  echo "$prefix"
}

resect_need_cargo() {
  if ! command -v cargo >/dev/null 2>&1; then
    echo "cargo not found: install Rust with rustup (https://rustup.rs) or 'apt-get install cargo'" >&2
    return 1
  fi
}
