#!/usr/bin/env bash
# Set up a development/CI environment for cpgdesign from scratch:
#  - Debian packages for building and running generated C (host gcc, Arm GCC + newlib, QEMU)
#    and cmake, cppcheck, Frama-C (frama-c-base, the proof of verification/proof.py), installed when missing and when we are root (apt-get update first;
#    both wait up to 10 minutes for an apt/dpkg lock another process holds, see apt_get);
#  - a virtual environment .venv with cpgdesign installed editable, plus the test extras.
# Idempotent: a second run only checks.
set -euo pipefail
cd "$(dirname "$0")/.."

DEBS=(gcc make cmake cppcheck clang-tidy gcc-arm-none-eabi libnewlib-arm-none-eabi qemu-system-arm frama-c-base)

# apt-get "$@", waiting up to APT_LOCK_WAIT seconds for the locks another apt or dpkg holds (on a fresh
# machine unattended upgrades may), instead of aborting with exit 100 before the virtual environment
# exists.  DPkg::Lock::Timeout makes apt-get wait for the dpkg lock; apt-get update takes the lock of
# /var/lib/apt/lists without waiting (apt 2.6), so a "Could not get lock" failure is retried here.
APT_LOCK_WAIT=600
apt_get() {
  local deadline=$((SECONDS + APT_LOCK_WAIT)) err rc told=
  err=$(mktemp)
  until apt-get -o DPkg::Lock::Timeout="$APT_LOCK_WAIT" "$@" 2>"$err"; do
    rc=$?
    if grep -q "Could not get lock" "$err" && [ "$SECONDS" -lt "$deadline" ]; then
      [ -n "$told" ] || echo "setup: apt-get $1: another process holds an apt lock; waiting" \
        "(up to ${APT_LOCK_WAIT} s)" >&2
      told=1
      sleep 5
    else
      cat "$err" >&2
      rm -f "$err"
      return "$rc"
    fi
  done
  cat "$err" >&2
  rm -f "$err"
}

missing=()
for p in "${DEBS[@]}"; do
  dpkg -s "$p" >/dev/null 2>&1 || missing+=("$p")
done
if [ "${#missing[@]}" -gt 0 ]; then
  if [ "$(id -u)" = 0 ]; then
    echo "setup: installing Debian packages: ${missing[*]}"
    export DEBIAN_FRONTEND=noninteractive
    apt_get update -qq
    apt_get install -y -qq --no-install-recommends "${missing[@]}" >/dev/null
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
