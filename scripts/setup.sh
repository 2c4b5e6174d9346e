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

# Debian packages through apt-get (sudo unless root), the package lists refreshed once
updated=""
apt_install() {
    local sudo=""; [ "$(id -u)" -ne 0 ] && sudo=sudo
    [ -n "$updated" ] || { $sudo apt-get update -qq && updated=1; } || return 1
    DEBIAN_FRONTEND=noninteractive $sudo apt-get install -y -qq "$@" >/dev/null
}

if ! has_petsc; then
    # Debian's petsc4py lives outside sys.path (/usr/lib/petsc is an alternative that
    # only petsc-dev provides), so point the venv at its dist-packages directly.
    find_debian() { ls -d /usr/lib/petscdir/petsc*/*-real/lib/python3/dist-packages 2>/dev/null | sort -V | tail -n 1; }
    dir=$(find_debian || true)
    if [ -z "$dir" ]; then
        echo "setup: petsc4py missing, installing Debian's python3-petsc4py" >&2
        apt_install python3-petsc4py
        dir=$(find_debian)
    fi
    echo "$dir" > "$site/petsc_debian.pth"
fi

# MUMPS and UMFPACK factor in dense BLAS kernels, and Debian's default libblas.so.3 is the
# reference BLAS; OpenBLAS is its drop-in alternative (serial: one thread a process, as the
# suite's and a study's processes are). On it MUMPS took an IMPL-EX run of 26 364 unknowns
# in 0.71 x the time of PETSc's own LU (docs/benchmarks.md, "The factor package by size");
# on the reference BLAS in 1.3 x. Optional: without it everything runs, large runs slower.
has_openblas() { ldconfig -p 2>/dev/null | grep -q 'libopenblas'; }
if ! has_openblas && command -v apt-get >/dev/null 2>&1; then
    echo "setup: installing OpenBLAS (libopenblas0-serial) for PETSc's factor packages" >&2
    apt_install libopenblas0-serial \
        || echo "setup: OpenBLAS not installed; the reference BLAS is used (slower MUMPS)" >&2
fi

"$VENV/bin/python" -m pip install -q --upgrade pip >/dev/null
"$VENV/bin/python" -m pip install -q -c constraints.txt -e '.[test]'
has_petsc || { echo "setup: petsc4py still not importable from $VENV" >&2; exit 1; }
# the numba kernels compiled once into their cache (~18 s), not by each process that needs them
"$VENV/bin/python" scripts/warm_kernels.py \
    || echo "setup: the kernels were not compiled ahead; each process compiles them" >&2
touch "$VENV/.installed"
