#!/usr/bin/env bash
# Installs every Debian package nlcs needs to build, test and benchmark.
# Idempotent: run as root on Debian 12; packages already present are kept.
set -euo pipefail
packages=(
  g++ cmake ninja-build pkg-config git clang-format
  libeigen3-dev libfftw3-dev libnlopt-cxx-dev libnlopt-dev
  libboost-program-options-dev libhdf5-dev hdf5-tools
  doctest-dev libtomlplusplus-dev nlohmann-json3-dev libcfitsio-dev libpng-dev zlib1g-dev libbenchmark-dev
  python3-numpy python3-scipy python3-h5py python3-astropy  # astropy: tests/cli/fits_out.sh checks the FITS output
  pybind11-dev python3-pybind11 python3-dev python3-pytest python3-matplotlib  # python/: the module, its tests, examples/
  libaravis-dev libusb-1.0-0-dev aravis-tools  # hw/aravis_camera; its .pc needs libusb's; the GigE simulator for tests/cli/aravis.sh
  libopenmpi-dev openmpi-bin  # sweep/: nlcs sweep over MPI ranks (mpirun)
  clang libclang-rt-14-dev llvm  # fuzz/: libFuzzer + sanitizer runtimes, llvm-symbolizer for reports
  chromium  # tests/cli/report.sh: the HTML report in a headless browser
)
missing=()
for p in "${packages[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
if [ ${#missing[@]} -eq 0 ]; then
  echo "install-deps: all ${#packages[@]} packages present"
  exit 0
fi
if [ "$(id -u)" -ne 0 ]; then
  echo "install-deps: missing ${missing[*]}; run this script as root (or with sudo)" >&2
  exit 1
fi
export DEBIAN_FRONTEND=noninteractive
apt-get update -q
apt-get install -y -q --no-install-recommends "${missing[@]}"
