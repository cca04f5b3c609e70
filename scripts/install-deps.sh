#!/usr/bin/env bash
# Installs relume's build and test dependencies from Debian 12 packages.
# Idempotent: packages already present are left alone; safe to run again.
# Run as root (or with sudo available). Nothing is downloaded outside apt.
set -euo pipefail

packages=(
  build-essential cmake pkg-config ninja-build
  libembree-dev        # Embree 3: ray tracing
  libopenexr-dev       # OpenEXR 3: multi-layer EXR output
  libopenimageio-dev   # OpenImageIO: textures, PNG previews
  openimageio-tools    # oiiotool, handy for checking outputs
  libopenvdb-dev libboost-iostreams-dev  # OpenVDB (its CMake module needs Boost iostreams)
  libopenvdb-tools     # vdb_print
  libglm-dev           # GLM: vector maths
  libtinygltf-dev      # tinygltf: glTF 2.0 loading
  nlohmann-json3-dev   # JSON (tinygltf's own json.hpp is not installed separately)
  libgtest-dev         # GoogleTest
  libtbb-dev           # TBB: threads
  fonts-dejavu-core    # DejaVu Sans Mono: labels drawn into PNG contact sheets
  libxxhash-dev        # xxHash64 checksums
  libfmt-dev           # fmt: text formatting
  libeigen3-dev        # Eigen: linear algebra (compact playback representation)
  libcpp-httplib-dev   # cpp-httplib: relume-view's HTTP server
  jq                   # JSON edits in tools/hostile/hostile-run.sh
  clang libclang-rt-14-dev  # libFuzzer and sanitizers
)

missing=()
for p in "${packages[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done

if [ ${#missing[@]} -eq 0 ]; then
  echo "install-deps: all ${#packages[@]} packages already installed"
  exit 0
fi

SUDO=""
if [ "$(id -u)" -ne 0 ]; then SUDO="sudo"; fi
echo "install-deps: installing ${missing[*]}"
export DEBIAN_FRONTEND=noninteractive
$SUDO apt-get update -qq
$SUDO apt-get install -y -qq --no-install-recommends "${missing[@]}"
echo "install-deps: done"
