#!/usr/bin/env bash
# Install from Debian the DEM codes beadcol drives that are missing here (needs root):
# LAMMPS (lmp) with Open MPI (mpirun), LIGGGHTS-PUBLIC (liggghts), Yade (yade, ~740 MB),
# ESyS-Particle 2.3.5 (esysparticle, esys-particle: ~265 MB download);
# chromium for the report page's browser test (tests/cli/test_page.py, through Playwright);
# gcc for the C program of the column protocol's test (tests/engines/test_command.py).
# KRATOS DEM comes from PyPI with the test extras (pip install -e '.[test]').
set -euo pipefail
missing=()
for pair in lmp:lammps mpirun:openmpi-bin liggghts:liggghts yade:yade esysparticle:esys-particle \
    chromium:chromium gcc:gcc; do
    command -v "${pair%%:*}" >/dev/null || missing+=("${pair#*:}")
done
if ((${#missing[@]})); then
    apt-get update -qq
    DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends "${missing[@]}"
fi
