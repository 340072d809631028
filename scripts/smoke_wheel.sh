#!/usr/bin/env bash
# Installs a built wheel into a fresh virtual environment, away from the source tree, and runs it as a user
# would: `rptrack --version`, `python -m rptrack --version` and a short `rptrack demo`. It shows that the
# wheel is complete (the extension module and every Python module are inside it, nothing is imported from
# the checkout) and that its dependencies resolve from PyPI.
#
#   scripts/smoke_wheel.sh dist/rptrack-*.whl
set -euo pipefail
wheel="$(cd "$(dirname "$1")" && pwd)/$(basename "$1")"
work="$(mktemp -d)"
trap 'rm -rf "$work"' EXIT
start=$SECONDS
python3 -m venv "$work/venv"
"$work/venv/bin/python" -m pip install -q --disable-pip-version-check "$wheel"
cd "$work"  # no checkout on sys.path: the package can only come from the venv
"$work/venv/bin/python" - <<'PY'
import pathlib, rptrack, rptrack._core
where = pathlib.Path(rptrack.__file__).resolve()
assert "site-packages" in where.parts, f"rptrack imported from {where}, not from the virtual environment"
print(f"rptrack {rptrack.__version__} from {where.parent}")
PY
"$work/venv/bin/rptrack" --version
"$work/venv/bin/python" -m rptrack --version
"$work/venv/bin/rptrack" demo --duration 8 --out "$work/demo" | tee "$work/demo.log"
grep -q "^accuracy: .*RMSE" "$work/demo.log"
test -s "$work/demo/estimate.tum"
echo "wheel smoke test passed in $((SECONDS - start)) s: $(basename "$wheel")"
