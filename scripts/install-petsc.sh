#!/usr/bin/env bash
# Install the optional distributed engine: PETSc (Debian's petsc-dev, with GAMG and
# hypre), the Open MPI runtime, mpi4py (binary wheel, bound to the system's Open MPI)
# and petsc4py built from source against that PETSc.  Each piece is skipped when it
# is already there, so a second run is a fast no-op.
#
# Debian's own python3-petsc4py is built for the system NumPy and fails to import
# beside NumPy 2; building petsc4py against the system PETSc avoids that.
#
#   scripts/install-petsc.sh            # as root (or with sudo available)
#   PYTHON=.venv/bin/python scripts/install-petsc.sh   # another interpreter
set -euo pipefail

PYTHON=${PYTHON:-python}
PETSC4PY_VERSION=${PETSC4PY_VERSION:-3.18.5}

SUDO=""
if [ "$(id -u)" -ne 0 ]; then SUDO="sudo"; fi

have_python_module() { "$PYTHON" -c "import $1" >/dev/null 2>&1; }

if ! pkg-config --exists PETSc || ! command -v mpiexec >/dev/null 2>&1; then
    echo "install-petsc: installing petsc-dev and Open MPI (apt-get)"
    $SUDO apt-get update -qq
    $SUDO env DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends \
        petsc-dev openmpi-bin libopenmpi-dev pkg-config >/dev/null
fi
# where the system's PETSc lives, as its pkg-config file says (unless PETSC_DIR is given)
PETSC_DIR=${PETSC_DIR:-$(pkg-config --variable=prefix PETSc)}
export PETSC_DIR

if ! have_python_module mpi4py; then
    echo "install-petsc: installing mpi4py (binary wheel)"
    "$PYTHON" -m pip install -q --only-binary mpi4py 'mpi4py>=4.1,<5'
fi

if ! "$PYTHON" -c "import petsc4py; petsc4py.init([]); from petsc4py import PETSc" \
        >/dev/null 2>&1; then
    echo "install-petsc: building petsc4py $PETSC4PY_VERSION against $PETSC_DIR"
    # petsc4py 3.18 predates Cython 3 (this replaces a Cython 3 in the environment)
    "$PYTHON" -m pip install -q 'cython<3' numpy setuptools wheel
    "$PYTHON" -m pip install -q --no-build-isolation --no-binary petsc4py \
        "petsc4py==$PETSC4PY_VERSION"
fi

"$PYTHON" - <<'PY'
import petsc4py

petsc4py.init([])
from petsc4py import PETSc

print(f"install-petsc: petsc4py {petsc4py.__version__}, PETSc "
      f"{'.'.join(map(str, PETSc.Sys.getVersion()))}")
PY
