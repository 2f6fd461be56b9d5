#!/usr/bin/env bash
# The wheel as a user gets it: build it, check what it ships, install it in a clean virtual
# environment and run it from outside the repository.
#
#   scripts/check_wheel.sh                      # PYTHON=python3 by default
#   PYTHON=.venv/bin/python scripts/check_wheel.sh
#
# Checks: the wheel holds LICENSE in its dist-info, the shipped scenarios and robot models, and
# declares the optional packages only under their extras; in a fresh venv with the core alone,
# `swell --version` prints the wheel's version, a shipped scenario runs (2 s of control) and
# writes its files, and a feature whose extra is missing (`swell sweep`) fails with exit status 2
# and an error naming that extra. .ci/run calls this after `make test`. It takes one to a few
# minutes, most of it installing the dependencies (pip's cache and find-links serve them).
set -euo pipefail
ROOT="$(cd "$(dirname "$0")/.." && pwd)"
PYTHON="${PYTHON:-python3}"
WORK="$(mktemp -d "${TMPDIR:-/tmp}/swell-wheel.XXXXXX")"
trap 'rm -rf "$WORK"' EXIT
start=$SECONDS
say() { printf 'check_wheel: %s (%d s)\n' "$1" $((SECONDS - start)); }
fail() { printf 'check_wheel: FAILED: %s\n' "$1" >&2; exit 1; }

"$PYTHON" -m pip wheel --quiet --no-deps --wheel-dir "$WORK/dist" "$ROOT" > "$WORK/pip.log" 2>&1 ||
    { cat "$WORK/pip.log"; fail "pip wheel"; }
wheel=$(ls "$WORK"/dist/swell-*.whl)
say "built $(basename "$wheel")"

"$PYTHON" - "$wheel" <<'EOF' || fail "the wheel's contents"
import sys, zipfile
from email.parser import Parser

names = zipfile.ZipFile(sys.argv[1]).namelist()
def has(pattern_end):
    return any(n.endswith(pattern_end) for n in names)

missing = [p for p in ("dist-info/licenses/LICENSE", "swell/sim/scenarios/ch4_unconstrained.toml",
                       "swell/robots/library/sawyer.urdf", "swell/_extras.py") if not has(p)]
meta_name = next(n for n in names if n.endswith(".dist-info/METADATA"))
meta = Parser().parsestr(zipfile.ZipFile(sys.argv[1]).read(meta_name).decode())
requires = meta.get_all("Requires-Dist") or []
optional = {"distributed": "sweep", "scikit-learn": "gp", "rosbags": "ros", "ahrs": "imu",
            "statsmodels": "analysis"}
wrong = [r for r in requires for pkg, extra in optional.items()
         if r.lower().startswith(pkg) and f'extra == "{extra}"' not in r]
if missing or wrong:
    sys.exit(f"missing from the wheel: {missing}; optional packages not under their extra: {wrong}")
print(f"check_wheel: the wheel holds LICENSE, scenarios, robot models; "
      f"{len(requires)} Requires-Dist, optional ones under their extras")
EOF

"$PYTHON" -m venv "$WORK/venv"
"$WORK/venv/bin/pip" install --quiet "$wheel" > "$WORK/pip.log" 2>&1 ||
    { cat "$WORK/pip.log"; fail "pip install of the wheel"; }
say "installed in a clean virtual environment: $(du -sm "$WORK/venv" | cut -f1) MB"

cd "$WORK"  # outside the repository: only the installed wheel can answer
expected="swell $(basename "$wheel" | cut -d- -f2)"
version=$("$WORK/venv/bin/swell" --version)
[ "$version" = "$expected" ] || fail "swell --version printed '$version', expected '$expected'"
say "$version"

if "$WORK/venv/bin/python" -c "import distributed" 2>/dev/null; then
    fail "the core install pulled in distributed, which only the sweep extra should"
fi
MPLBACKEND=Agg "$WORK/venv/bin/swell" run ch4_unconstrained --duration 2 --out "$WORK/run" \
    > "$WORK/run.log" 2>&1 || { cat "$WORK/run.log"; fail "swell run ch4_unconstrained"; }
for f in metrics.json timeseries.npz report.md; do
    [ -s "$WORK/run/$f" ] || fail "swell run wrote no $f"
done
say "swell run ch4_unconstrained --duration 2 wrote $(ls "$WORK/run" | wc -l) files"

set +e
"$WORK/venv/bin/swell" sweep ch4_unconstrained --set sensor.latency=0.0,0.02 --duration 2 \
    --workers 2 --out "$WORK/sweep" > "$WORK/sweep.log" 2>&1
status=$?
set -e
grep -q "pip install 'swell\[sweep\]'" "$WORK/sweep.log" && [ "$status" -eq 2 ] || {
    cat "$WORK/sweep.log"; fail "swell sweep without the sweep extra: status $status"; }
say "swell sweep without its extra: exit 2, $(grep -o "pip install 'swell\[sweep\]'" "$WORK/sweep.log")"
say "passed"
