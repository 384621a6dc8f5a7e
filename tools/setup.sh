#!/usr/bin/env bash
# Set up a development/CI environment for cpgdesign from scratch:
#  - Debian packages for building and running generated C (host gcc, Arm GCC + newlib, QEMU)
#    and cmake, cppcheck, installed when missing and when we are root (apt-get update first);
#  - a virtual environment .venv with cpgdesign installed editable, plus the test extras.
# Idempotent: a second run only checks.
set -euo pipefail
cd "$(dirname "$0")/.."

DEBS=(gcc make cmake cppcheck clang-tidy gcc-arm-none-eabi libnewlib-arm-none-eabi qemu-system-arm)
missing=()
for p in "${DEBS[@]}"; do
  dpkg -s "$p" >/dev/null 2>&1 || missing+=("$p")
done
if [ "${#missing[@]}" -gt 0 ]; then
  if [ "$(id -u)" = 0 ]; then
    echo "setup: installing Debian packages: ${missing[*]}"
    export DEBIAN_FRONTEND=noninteractive
    apt-get update -qq
    apt-get install -y -qq --no-install-recommends "${missing[@]}" >/dev/null
  else
    echo "setup: warning: not root, cannot install ${missing[*]} (code generation tests need them)" >&2
  fi
fi

PY=${PYTHON:-python3}
if [ ! -x .venv/bin/python ]; then
  echo "setup: creating .venv"
  "$PY" -m venv .venv
fi
.venv/bin/python -m pip install -q --upgrade pip
.venv/bin/python -m pip install -q -e '.[test]'
echo "setup: ready ($(.venv/bin/python -c 'import casadi, sys; print("python", sys.version.split()[0], "casadi", casadi.__version__)'))"
