#!/usr/bin/env bash
# tools/setup.sh - idempotent set-up of everything thmb needs on a Debian 12 machine.
#
#   1. Debian packages (apt-get, as root): installs only the missing ones.
#   2. A project-local virtual environment ./.venv from the pinned requirements.txt,
#      with the host harness (host/) installed in editable mode.
#   3. The C++ Pinocchio plant build/host/libthmbsim.so (`make sim`, about 80 s once; make skips it when it is
#      up to date), which every simulating command then uses (25x faster than the Python plant).
#
# Prints what it does, skips what is already there, and fails with a clear message when a
# package is missing and it is not root. Re-running it is cheap (a few dpkg queries).
set -euo pipefail

cd "$(dirname "$0")/.."

DEB_PACKAGES=(
  build-essential make git pkg-config
  libcmocka-dev libeigen3-dev
  gcc-arm-none-eabi libnewlib-arm-none-eabi binutils-arm-none-eabi
  qemu-system-arm qemu-system-x86 linux-image-amd64 busybox-static kmod
  can-utils iproute2
  cppcheck clang clang-tidy llvm libclang-rt-14-dev gcc-multilib
  valgrind
  python3 python3-venv
)

missing=()
for p in "${DEB_PACKAGES[@]}"; do
  if ! dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed"; then
    missing+=("$p")
  fi
done

if ((${#missing[@]})); then
  if [[ $(id -u) -ne 0 ]]; then
    echo "setup: missing Debian packages: ${missing[*]}" >&2
    echo "setup: run 'make setup' as root, or: sudo apt-get install ${missing[*]}" >&2
    exit 1
  fi
  echo "setup: apt-get install ${missing[*]}"
  export DEBIAN_FRONTEND=noninteractive
  apt-get update -qq
  apt-get install -y -qq --no-install-recommends "${missing[@]}" >/dev/null
else
  echo "setup: Debian packages present (${#DEB_PACKAGES[@]})"
fi

PY=${PYTHON:-python3}
stamp=.venv/.thmb-setup
want=$(cat requirements.txt host/pyproject.toml | sha256sum | cut -d' ' -f1)
if [[ -f $stamp && $(cat "$stamp") == "$want" ]]; then
  echo "setup: .venv up to date"
  # make's rule for the stamp also depends on this script: renew its time, or the `make sim` below (whose rule
  # needs the stamp) would run this script again, and again
  touch "$stamp"
else
  if [[ ! -x .venv/bin/python ]]; then
    echo "setup: creating .venv ($($PY --version))"
    "$PY" -m venv .venv
  fi
  echo "setup: pip install -r requirements.txt"
  .venv/bin/pip install -q --disable-pip-version-check -r requirements.txt
  echo "setup: pip install -e host/"
  .venv/bin/pip install -q --disable-pip-version-check --no-deps --no-build-isolation -e host/ >/dev/null 2>&1
  echo "$want" > "$stamp"
fi
# The fast plant (needs the venv's Pinocchio headers, hence after step 2). The stamp is written by now, so the
# sub-make does not run this script again.
if "${MAKE:-make}" --no-print-directory -q sim 2>/dev/null; then
  echo "setup: C++ plant up to date ($(${MAKE:-make} --no-print-directory -s print-sim-so))"
else
  echo "setup: building the C++ plant (make sim, about 80 s)"
  "${MAKE:-make}" --no-print-directory sim
fi
echo "setup: done"
