#!/usr/bin/env bash
# Release artefacts: a manylinux2014 wheel (glibc 2.17+: Ubuntu 18.04/20.04 and every later Linux on x86_64,
# one abi3 wheel for CPython 3.10 and later) and an sdist, into DIST (default dist/), each checked by
# scripts/check_wheel.py (platform tag, newest glibc symbol the extension needs, sdist contents).
#
#   scripts/build_wheels.sh [DIST]
#
# Why zig: a plain `maturin build` links against this machine's glibc (2.36 here) and tags the wheel
# manylinux_2_35 or so, which does not install on Ubuntu 20.04 (glibc 2.31), where ROS 1 Noetic labs are;
# `--zig` links with zig's cc against glibc 2.17 stubs, no manylinux docker image needed. ziglang and
# maturin come from PyPI. The build has its own CARGO_TARGET_DIR, so the editable install's
# python/rptrack/_core*.so and target/ of a developer's checkout are left alone.
set -euo pipefail
cd "$(dirname "$0")/.."
DIST="${1:-dist}"
mkdir -p "$DIST"
DIST="$(cd "$DIST" && pwd)"
python3 -m pip --version >/dev/null
python3 -c "import ziglang" 2>/dev/null || python3 -m pip install -q "ziglang>=0.13,<0.18"
command -v maturin >/dev/null || python3 -m pip install -q "maturin>=1.9,<2"
rm -f "$DIST"/rptrack-*.whl "$DIST"/rptrack-*.tar.gz
export CARGO_TARGET_DIR="${RPTRACK_WHEEL_TARGET:-$PWD/target/manylinux}"
start=$SECONDS
maturin build --release --zig --compatibility manylinux2014 --out "$DIST" --quiet
maturin sdist --out "$DIST"
echo "built in $((SECONDS - start)) s:"
python3 scripts/check_wheel.py "$DIST"/rptrack-*.whl "$DIST"/rptrack-*.tar.gz
