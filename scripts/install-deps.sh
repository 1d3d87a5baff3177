#!/usr/bin/env bash
# Installs the Debian packages basrelief builds with, when they are missing.
# Safe to run again: it only calls apt-get when a package is not installed.
set -euo pipefail

packages=(
  build-essential cmake pkg-config
  libeigen3-dev        # dense/sparse linear algebra, SimplicialLDLT
  libopencv-dev        # Canny, distance transform, drawing; the tests' independent image codecs
  libpng-dev           # reading and writing PNG images
  libdeflate-dev       # inflating the common PNG whole (libtiff links it too)
  libtiff-dev          # reading and writing TIFF images (4.5 or later: TIFFOpenOptions)
  libopenexr-dev       # reading and writing OpenEXR images
  libcgal-dev libgmp-dev libmpfr-dev  # Delaunay / constrained triangulation
  zlib1g-dev           # PNG chunk checks before decoding
  unzip                # tests: unpacking 3MF files
  libfftw3-dev         # DCT for the fast Poisson preconditioner
  libsuitesparse-dev   # CHOLMOD: the appearance-mimicking QP (schuller2014); AMD: the adaptive meshes' LDL^T ordering
  lib3mf-dev libzip-dev  # 3MF output (the 3MF Consortium's library; its .pc links -lzip)
  libassimp-dev        # tests and bench: the reference reader the mesh parsers are checked against
  libembree-dev        # ray casting for rendering models (issue 4)
  libcli11-dev         # the CLI's options
  nlohmann-json3-dev   # the CLI's report, the benchmarks
  libgtest-dev         # tests
  libcpp-httplib-dev   # `basrelief studio`'s HTTP server
  chromium             # the studio's browser test (headless, driven by playwright-core)
  iproute2             # tests: ss, the studio's listening backlog
  python3-dev python3-pybind11 python3-numpy python3-pytest  # the Python module and its tests
)

# npm installs three.js for the studio's page (web/package-lock.json); Debian's nodejs and npm
# unless a Node.js is already installed some other way (Debian's npm conflicts with it).
if ! command -v npm >/dev/null; then packages+=(nodejs npm); fi

missing=()
for p in "${packages[@]}"; do
  status=$(dpkg-query -W -f='${Status}' "$p" 2>/dev/null || true)
  [[ "$status" == "install ok installed" ]] || missing+=("$p")
done
[[ ${#missing[@]} -eq 0 ]] && exit 0

echo "install-deps: installing ${missing[*]}" >&2
sudo_cmd=()
if [[ $(id -u) -ne 0 ]]; then
  if command -v sudo >/dev/null; then sudo_cmd=(sudo); else
    echo "install-deps: missing packages (${missing[*]}) and not root; install them with apt-get" >&2
    exit 1
  fi
fi
export DEBIAN_FRONTEND=noninteractive
"${sudo_cmd[@]}" apt-get update -qq
"${sudo_cmd[@]}" apt-get install -y -qq --no-install-recommends "${missing[@]}" >/dev/null
