#!/usr/bin/env bash
# Sets up .venv with petsc4py, numpy<2 and the package (editable).  Idempotent:
# `make` calls it only when pyproject.toml or constraints.txt changed.
set -euo pipefail
cd "$(dirname "$0")/.."
VENV=.venv
PYTHON=${PYTHON:-python3}

if [ ! -x "$VENV/bin/python" ]; then
    "$PYTHON" -m venv "$VENV"
fi
site=$("$VENV/bin/python" -c 'import sysconfig; print(sysconfig.get_paths()["purelib"])')

has_petsc() { "$VENV/bin/python" -c 'import petsc4py.PETSc' >/dev/null 2>&1; }

if ! has_petsc; then
    # Debian's petsc4py lives outside sys.path (/usr/lib/petsc is an alternative that
    # only petsc-dev provides), so point the venv at its dist-packages directly.
    find_debian() { ls -d /usr/lib/petscdir/petsc*/*-real/lib/python3/dist-packages 2>/dev/null | sort -V | tail -n 1; }
    dir=$(find_debian || true)
    if [ -z "$dir" ]; then
        echo "setup: petsc4py missing, installing Debian's python3-petsc4py" >&2
        SUDO=""; [ "$(id -u)" -ne 0 ] && SUDO=sudo
        $SUDO apt-get update -qq
        DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq python3-petsc4py >/dev/null
        dir=$(find_debian)
    fi
    echo "$dir" > "$site/petsc_debian.pth"
fi

"$VENV/bin/python" -m pip install -q --upgrade pip >/dev/null
"$VENV/bin/python" -m pip install -q -c constraints.txt -e '.[test]'
has_petsc || { echo "setup: petsc4py still not importable from $VENV" >&2; exit 1; }
touch "$VENV/.installed"
