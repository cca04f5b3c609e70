#!/usr/bin/env bash
# Installs relume's build and test dependencies from Debian 12 packages.
# Idempotent: packages already present are left alone; safe to run again.
# Run as root (or with sudo available). Nothing is downloaded outside apt, but
# for the browser test's puppeteer-core from the npm registry (pinned by
# tests/browser/package-lock.json).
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
  libboost-dev         # Boost.Beast (header-only): relume-view's WebSocket frame stream
  libturbojpeg0-dev    # libjpeg-turbo: relume-view's moving frames as JPEG
  jq                   # JSON edits in tools/hostile/hostile-run.sh
  python3              # tests/precompute/with_lightmap_uvs.py, tools/walks/*.py
  curl                 # relume-view from the shell (cli.view.grow_kill, hostile-run.sh)
  clang libclang-rt-14-dev  # libFuzzer and sanitizers
  chromium             # relume-view's browser test (tests/browser), headless
  slurmctld slurmd slurm-client munge  # one-node Slurm cluster for relume-bake's tests (scripts/slurm-local.sh)
)
# Node.js for the browser test's puppeteer-core: the machine's own when it has
# one, else Debian's.
if ! command -v node > /dev/null || ! command -v npm > /dev/null; then
  packages+=(nodejs npm)
fi

missing=()
for p in "${packages[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done

SUDO=""
if [ "$(id -u)" -ne 0 ]; then SUDO="sudo"; fi
if [ ${#missing[@]} -eq 0 ]; then
  echo "install-deps: all ${#packages[@]} packages already installed"
else
  echo "install-deps: installing ${missing[*]}"
  export DEBIAN_FRONTEND=noninteractive
  $SUDO apt-get update -qq
  $SUDO apt-get install -y -qq --no-install-recommends "${missing[@]}"
fi

# puppeteer-core from the npm registry, at the version package-lock.json pins;
# it drives Debian's chromium (puppeteer-core downloads no browser).
cd "$(dirname "$0")/../tests/browser"
if [ ! -d node_modules/puppeteer-core ] || [ package-lock.json -nt node_modules/.package-lock.json ]; then
  echo "install-deps: npm ci in tests/browser (puppeteer-core)"
  npm ci --no-audit --no-fund --loglevel=error
fi
echo "install-deps: done"
