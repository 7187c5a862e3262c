#!/usr/bin/env bash
# Build the wheel, install it into a fresh virtual environment and use it from an empty
# folder (not the checkout): the package must carry its templates, scenes and campaigns.
set -euo pipefail
PYTHON=${PYTHON:-python3}
root=$(cd "$(dirname "$0")/.." && pwd)
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
"$PYTHON" -m venv "$work/venv"
"$work/venv/bin/python" -m pip install --quiet --upgrade pip
"$work/venv/bin/python" -m pip wheel --quiet --no-deps --wheel-dir "$work/dist" "$root"
wheel=$(ls "$work"/dist/beadcol-*.whl)
"$work/venv/bin/python" -m pip install --quiet "$wheel[kratos]"
mkdir "$work/empty"
cd "$work/empty"
bin="$work/venv/bin"
set -x
"$bin/beadcol" info
"$bin/beadcol" list
"$bin/beadcol" run paper --engine native --engine linear --engine lammps \
    --set column.n_beads=10 --set column.length=5.0 --set run.transient_periods=2 \
    --set run.periods=4 --set run.steady=false --out paper.csv
grep -q '^[0-9a-f]*,lammps,ok,' paper.csv
# the other codes' input templates come with the package (where the codes are installed);
# short smoke runs, not steady states (run.steady = false)
for code in liggghts yade kratos; do
    if "$bin/beadcol" info | grep -q "^ *$code: .*unavailable"; then continue; fi
    "$bin/beadcol" run glass_restitution --engine "$code" --set column.n_beads=5 \
        --set drive.kind=wall --set drive.ramp_periods=0 --set run.transient_periods=1 \
        --set run.periods=2 --set run.steady=false --out "$code.csv"
    grep -q ",$code,ok," "$code.csv"
done
"$bin/beadcol" sweep default --out default --workers 2
"$bin/beadcol" report default
test -s default/agreement_summary.csv && test -s default/response.png
"$bin/beadcol" copy paper default --to edit
test -s edit/paper.toml && test -s edit/default.toml
if grep -q "$work/venv" default/results.csv; then  # rows name shipped scenes, not paths
    echo "results.csv holds paths of the installation" >&2
    exit 1
fi
grep -q ',paper,' default/results.csv  # the source column: the shipped name
