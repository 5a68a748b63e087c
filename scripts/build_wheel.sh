#!/usr/bin/env bash
# Builds sloshy for other machines into dist/:
#   - the wheel, sloshy-<version>-cp311-abi3-manylinux2014_x86_64.manylinux_2_17_x86_64.whl:
#     one wheel for every CPython >= 3.11 (abi3) on x86_64 Linux with glibc >= 2.17. maturin
#     links it with zig against glibc 2.17's symbols (so the build host's glibc may be newer),
#     and its auditwheel check fails the build if the library still needs a newer symbol or a
#     shared library outside the manylinux set;
#   - the sdist, sloshy-<version>.tar.gz: the source, built with Rust where no wheel fits.
# maturin and zig (PyPI's ziglang) go into the virtual environment VENV (default .venv, made
# with PYTHON, default python3, if missing). Cargo's usual variables apply (CARGO_BUILD_JOBS,
# CARGO_TARGET_DIR); a zig build lands in its own target/x86_64-unknown-linux-gnu/ and leaves
# the build of `pip install .` alone.
set -euo pipefail
cd "$(dirname "$0")/.."

venv=${VENV:-.venv}
[ -x "$venv/bin/python" ] || "${PYTHON:-python3}" -m venv "$venv"
bin=$(cd "$venv/bin" && pwd)
"$bin/python" -m pip install --quiet "maturin[zig]>=1.9.4,<2"

rm -f dist/sloshy-*.whl dist/sloshy-*.tar.gz
# maturin runs zig as `python -m ziglang` with the python first on the PATH
PATH="$bin:$PATH" maturin build --release --zig --compatibility manylinux2014 \
  --auditwheel check --interpreter "$bin/python" --out dist
PATH="$bin:$PATH" maturin sdist --out dist
ls -l dist/sloshy-*
