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
mkdir "$work/empty"
cd "$work/empty"
bin="$work/venv/bin"
# The base install first: no MPI, no LAMMPS executable, no Dask in the environment's bin/ (they
# would shadow the user's own lmp and mpirun); the native solver and the references run, and
# the in-process LAMMPS engine says it is not installed.
"$work/venv/bin/python" -m pip install --quiet "$wheel"
for program in lmp mpirun mpiexec dask; do
    if [ -e "$bin/$program" ]; then
        echo "the base install put $program into the environment's bin/" >&2
        exit 1
    fi
done
set -x
"$bin/beadcol" info >info_base.txt || true  # exit 1: an engine is unavailable here
cat info_base.txt
grep -q '^ *lammps: .*unavailable' info_base.txt
"$bin/beadcol" run paper --engine native --engine linear --set column.n_beads=10 \
    --set column.length=5.0 --set run.transient_periods=2 --set run.periods=4 \
    --set run.steady=false --out base.csv
grep -q '^[0-9a-f]*,native,ok,' base.csv
# then the extras of the LAMMPS module (with MPICH) and KRATOS
"$work/venv/bin/python" -m pip install --quiet "$wheel[mpi,kratos]"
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
