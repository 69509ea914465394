#!/usr/bin/env bash
# Installs what the build and the tests need, on Debian/Ubuntu as root; elsewhere prints the command.
# Usage: scripts/ensure-deps.sh [build|test|demo|slurm|node]
set -euo pipefail
want=${1:-build}
pkgs=()
need() { # need COMMAND-OR-FILE PACKAGE
  case "$1" in
    /*) [ -e "$1" ] || pkgs+=("$2") ;;
    *) command -v "$1" >/dev/null 2>&1 || pkgs+=("$2") ;;
  esac
}
need cmake cmake
need gcc gcc
need make make
need /usr/include/suitesparse/umfpack.h libsuitesparse-dev
# the module links SuiteSparse, LAPACK and BLAS statically (one binary for every Blender)
compgen -G "/usr/lib/*/liblapack.a" >/dev/null || pkgs+=(liblapack-dev)
compgen -G "/usr/lib/*/libblas.a" >/dev/null || pkgs+=(libblas-dev)
need /usr/bin/python3 python3
python_inc=$(/usr/bin/python3 -c 'import sysconfig; print(sysconfig.get_paths()["include"])' 2>/dev/null || true)
[ -n "$python_inc" ] && [ -e "$python_inc/Python.h" ] || pkgs+=(python3-dev)
if [ "$want" = test ] || [ "$want" = demo ]; then
  need blender blender
  # optional at run time (pngread falls back to its own decoder); installed for the tests so that
  # both PNG decoders and their agreement are tested (docs/reliability.md, "Which decoder")
  need /usr/lib/python3/dist-packages/PIL/__init__.py python3-pil
fi
if [ "$want" = slurm ]; then  # the loopback cluster of scripts/slurm-cluster.sh
  pkgs=()
  need slurmctld slurmctld
  need slurmd slurmd
  need sbatch slurm-client
  need munged munge
fi
if [ "$want" = node ]; then  # the Flamenco job type's test
  pkgs=()
  need node nodejs
fi
[ ${#pkgs[@]} -eq 0 ] && exit 0
if [ "$(id -u)" = 0 ] && command -v apt-get >/dev/null 2>&1; then
  echo "Installing: ${pkgs[*]}" >&2
  export DEBIAN_FRONTEND=noninteractive
  apt-get update -q >/dev/null
  apt-get install -y -q --no-install-recommends "${pkgs[@]}" >/dev/null
else
  echo "Missing: ${pkgs[*]}. Install them with:" >&2
  echo "  sudo apt-get install ${pkgs[*]}" >&2
  exit 1
fi
