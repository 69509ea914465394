#!/usr/bin/env bash
# Debian chroots that carry a newer Blender than the host's, for the version matrix
# (docs/blender-versions.md): trixie -> Blender 4.3, sid -> Blender 5.2.
#
# Usage (as root):
#   scripts/chroot.sh NAME              create the chroot once and cache it (NAME = trixie | sid)
#   scripts/chroot.sh NAME run CMD...   run CMD inside, as root, in the caller's directory (when that
#                                       is in the repository or shared/; else in /)
#   scripts/chroot.sh NAME info         print the stamp of a finished chroot (blender=, python=, ...)
#   scripts/chroot.sh NAME path         print the chroot's directory
#   scripts/chroot.sh NAME remove       delete the cached chroot
#
# The chroot lives outside the repository, in $SAT_CHROOT_DIR/NAME (default
# /var/cache/sketch-transfer/chroots/NAME). A finished chroot holds the stamp file .sat-chroot-complete;
# a directory without it is a half-made chroot and is removed and made again.
#
# For `run`, /proc and /dev, the repository and the shared/ folder beside it are mounted inside at
# their host paths (the repository and shared/ read-only), so absolute paths and relative paths such as
# ../shared/data mean the same inside and out. The mounts are made in a private mount namespace
# (unshare), so they never show on the host and vanish with the command even if it is killed; they
# are also unmounted explicitly on exit, Ctrl-C or failure.
#
# Environment: SAT_CHROOT_DIR (parent of the chroots), SAT_DEBIAN_MIRROR (default
# http://deb.debian.org/debian), SAT_SHARED_DIR (default: shared/ beside the repository),
# SAT_CHROOT_NO_UNSHARE=1 (mount in the host's namespace, relying on the trap alone; for testing).
# Variables named SAT_* and BLENDER, CI and TERM are passed into `run`; put others on the command
# line with `env VAR=value CMD...`.
# Exit status: the command's for `run`; 3 when the chroot cannot be made (with one line saying why).
set -euo pipefail

me=chroot.sh
repo=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd -P)
shared=${SAT_SHARED_DIR:-$(dirname "$repo")/shared}
parent=${SAT_CHROOT_DIR:-/var/cache/sketch-transfer/chroots}
mirror=${SAT_DEBIAN_MIRROR:-http://deb.debian.org/debian}
need_mib=4096 # a chroot takes 1.0-1.4 GB, plus apt's downloaded archives until they are cleaned

die() { # die MESSAGE: the one line a caller (and scripts/test-matrix.sh) shows as the reason
  echo "$me: $name: cannot make the chroot: $*" >&2
  exit 3
}
note() { echo "$me: $name: $*" >&2; }

usage() {
  sed -n '5,11p' "${BASH_SOURCE[0]}" | sed 's/^# \{0,1\}//' >&2
  exit 2
}

[ $# -ge 1 ] || usage
name=$1
shift
case "$name" in
  trixie | sid) ;;
  *) echo "$me: unknown chroot '$name' (use trixie or sid)" >&2; exit 2 ;;
esac
action=${1:-create}
[ $# -ge 1 ] && shift
dir=$parent/$name
stamp=$dir/.sat-chroot-complete
log=$parent/$name.log

# Mount points at or below $1 in this mount namespace, deepest first.
mounts_below() {
  awk -v d="$1" '{ p = $5; gsub(/\\040/, " ", p); if (p == d || index(p, d "/") == 1) print p }' \
    /proc/self/mountinfo | sort -r
}

# Unmount everything at or below $1; true only when nothing is left mounted there.
unmount_below() {
  local m
  for m in $(mounts_below "$1"); do
    umount "$m" 2>/dev/null || umount -l "$m" 2>/dev/null || true
  done
  [ -z "$(mounts_below "$1")" ]
}

# Delete a chroot directory, never while anything (a bind-mounted repository!) is mounted inside it.
remove_dir() {
  [ -e "$1" ] || return 0
  unmount_below "$1" || { echo "$me: $name: still mounted below $1; not removing it" >&2; return 1; }
  rm -rf --one-file-system "$1"
}

# Run "$@" in a private mount namespace when the kernel allows one, so that mounts made there are
# private and vanish with the process.
have_unshare() { [ "${SAT_CHROOT_NO_UNSHARE:-0}" != 1 ] && unshare --mount --propagation private true 2>/dev/null; }
in_namespace() {
  if have_unshare; then
    unshare --mount --propagation private -- "$@"
  else
    "$@"
  fi
}

lock() { # lock MODE: serialise creation and removal against runs (-x exclusive, -s shared)
  mkdir -p "$parent"
  exec 9>"$parent/$name.lock"
  flock "$1" 9
}

# ---- creation ----------------------------------------------------------------------------------------

check_can_create() {
  [ "$(id -u)" = 0 ] || die "needs root (debootstrap, mount and chroot do); run it as root or with sudo"
  if ! command -v debootstrap >/dev/null 2>&1; then
    command -v apt-get >/dev/null 2>&1 || die "debootstrap is not installed and there is no apt-get to install it"
    note "installing debootstrap on the host"
    if ! { DEBIAN_FRONTEND=noninteractive apt-get install -y -q --no-install-recommends debootstrap ||
      { apt-get update -q && DEBIAN_FRONTEND=noninteractive apt-get install -y -q --no-install-recommends debootstrap; }; } \
      >>"$log" 2>&1; then
      die "debootstrap is not installed and 'apt-get install debootstrap' failed (see $log)"
    fi
    command -v debootstrap >/dev/null 2>&1 || die "apt-get installed debootstrap but it is not on PATH ($PATH)"
  fi
  local scripts=/usr/share/debootstrap/scripts
  [ -e "$scripts/$name" ] || die "this debootstrap does not know the suite '$name' (no $scripts/$name); install a newer debootstrap"
  local avail
  avail=$(df -Pm "$parent" | awk 'NR == 2 { print $4 }')
  [ "${avail:-0}" -ge "$need_mib" ] ||
    die "only ${avail:-0} MiB free on the filesystem of $parent, need $need_mib MiB (free space or set SAT_CHROOT_DIR)"
}

# Explain a failed step from its log: the first cause that matches, else the log's last line.
why_failed() { # why_failed STEP
  local cause
  if grep -qE 'Interrupt caught|^Interrupted' "$log"; then
    cause="$1 was interrupted; the next call starts again"
  elif grep -qi 'No space left on device' "$log"; then
    cause="the disk filled up ($(df -Ph "$parent" | awk 'NR == 2 { print $4 }') left on $parent)"
  elif grep -qiE 'Failed getting release file|Temporary failure resolving|Could not resolve|Connection (refused|timed out)|Network is unreachable|Failed to fetch|Unable to connect' "$log"; then
    cause="the mirror $mirror is unreachable ($(grep -iE 'Failed getting release file|Temporary failure resolving|Could not resolve|Connection|unreachable|Failed to fetch|Unable to connect' "$log" | tail -n 1 | cut -c1-160))"
  elif grep -qiE 'Release signed by unknown key|Invalid Release signature|NO_PUBKEY' "$log"; then
    cause="the mirror's Release file is signed by a key the host's debian-archive-keyring lacks (update it)"
  else
    cause="$1 failed: $(grep -v '^\s*$' "$log" | tail -n 1 | cut -c1-200)"
  fi
  echo "$cause (log: $log)"
}

# The part of creation that mounts: runs inside the private namespace (see in_namespace).
install_inside() {
  trap 'unmount_below "$dir" || true' EXIT
  trap 'exit 130' INT
  trap 'exit 143' TERM
  mount --bind /proc "$dir/proc"
  mount --rbind /dev "$dir/dev"
  mount --make-rslave "$dir/dev"
  local apt=(chroot "$dir" /usr/bin/env -i PATH=/usr/sbin:/usr/bin:/sbin:/bin HOME=/root LANG=C.UTF-8
    DEBIAN_FRONTEND=noninteractive apt-get -q -o Acquire::Check-Valid-Until=false)
  "${apt[@]}" update
  "${apt[@]}" install -y --no-install-recommends blender python3
  "${apt[@]}" clean
}

# Ask the chroot's Blender for the facts the matrix prints; written into the stamp.
probe_blender() {
  chroot "$dir" /usr/bin/env -i PATH=/usr/bin:/bin HOME=/root LANG=C.UTF-8 \
    blender -b --factory-startup --python-exit-code 1 --python-expr \
    'import bpy, sys; print("SATPROBE", bpy.app.version_string.split()[0], "%d.%d.%d" % sys.version_info[:3])'
}

create() {
  if [ -e "$stamp" ]; then
    return 0
  fi
  : >"$log"
  check_can_create
  if [ -e "$dir" ]; then
    note "removing the half-made chroot in $dir"
    remove_dir "$dir" || die "a half-made chroot in $dir still has something mounted inside; unmount it first"
  fi
  note "creating the chroot in $dir (a few minutes; log: $log)"
  local t0=$SECONDS
  mkdir -p "$dir"
  # debootstrap mounts /proc and /sys in the target itself; in a private namespace they cannot leak.
  in_namespace debootstrap --variant=minbase "$name" "$dir" "$mirror" >>"$log" 2>&1 ||
    die "$(why_failed debootstrap)"
  echo "deb $mirror $name main" >"$dir/etc/apt/sources.list"
  # sid's Release file may be past its Valid-Until on a snapshot mirror; no service may start inside.
  echo 'Acquire::Check-Valid-Until "false";' >"$dir/etc/apt/apt.conf.d/99sat-no-valid-until"
  printf '#!/bin/sh\nexit 101\n' >"$dir/usr/sbin/policy-rc.d"
  chmod 755 "$dir/usr/sbin/policy-rc.d"
  cp -L /etc/resolv.conf "$dir/etc/resolv.conf" 2>/dev/null || true
  # Blender lists mounted file systems through /etc/mtab, which minbase does not make.
  [ -e "$dir/etc/mtab" ] || ln -s ../proc/self/mounts "$dir/etc/mtab"
  in_namespace "${BASH_SOURCE[0]}" "$name" __install >>"$log" 2>&1 || die "$(why_failed 'apt-get install blender')"
  local probe
  probe=$(in_namespace "${BASH_SOURCE[0]}" "$name" __probe 2>>"$log" | grep '^SATPROBE' | tail -n 1) ||
    die "Blender was installed but does not start: $(why_failed 'blender -b')"
  local bver pver
  read -r _ bver pver <<<"$probe"
  {
    echo "suite=$name"
    echo "blender=$bver"
    echo "python=$pver"
    echo "created=$(date -u +%Y-%m-%dT%H:%M:%SZ)"
    echo "seconds=$((SECONDS - t0))"
    echo "mirror=$mirror"
  } >"$dir/.sat-chroot-tmp"
  mv "$dir/.sat-chroot-tmp" "$stamp"
  note "ready: Blender $bver, Python $pver, in $((SECONDS - t0)) s, $(du -sh --one-file-system "$dir" | cut -f1) in $dir"
}

# ---- running -------------------------------------------------------------------------------------------

# Runs inside the private namespace: mount, chroot, unmount (the trap covers failure and Ctrl-C).
run_inside() {
  local cwd=$1
  shift
  trap 'unmount_below "$dir" || echo "$me: $name: could not unmount everything below $dir" >&2' EXIT
  trap 'exit 130' INT
  trap 'exit 143' TERM
  mount --bind /proc "$dir/proc"
  mount --rbind /dev "$dir/dev"
  mount --make-rslave "$dir/dev"
  local src
  for src in "$repo" "$shared"; do
    [ -d "$src" ] || continue
    mkdir -p "$dir$src"
    mount --bind "$src" "$dir$src"
    mount -o remount,bind,ro "$dir$src"
  done
  local vars=(PATH=/usr/local/bin:/usr/bin:/bin:/usr/sbin:/sbin HOME=/root LANG=C.UTF-8) v
  for v in $(compgen -e); do
    case "$v" in SAT_* | BLENDER | CI | TERM) vars+=("$v=${!v}") ;; esac
  done
  # Only the repository and shared/ are the same inside; elsewhere start at the chroot's root.
  case "$cwd/" in
    "$repo"/* | "$shared"/*) ;;
    *) cwd=/ ;;
  esac
  local rc=0
  chroot "$dir" /usr/bin/env -i -C "$cwd" "${vars[@]}" "$@" || rc=$?
  exit "$rc"
}

case "$action" in
  create | run | remove)
    [ "$(id -u)" = 0 ] || { echo "$me: $name: cannot make the chroot: needs root (debootstrap, mount and chroot do); run it as root or with sudo" >&2; exit 3; }
    ;;
esac
case "$action" in
  create)
    lock -x
    create
    ;;
  run)
    [ $# -ge 1 ] || usage
    lock -x
    create
    flock -s 9 # creation done: let other runs share the chroot, keep removal out
    # exec, so that a signal sent to this process reaches the one that mounts (and its trap).
    if have_unshare; then
      exec unshare --mount --propagation private -- "${BASH_SOURCE[0]}" "$name" __run "$PWD" "$@"
    fi
    run_inside "$PWD" "$@"
    ;;
  info)
    [ -e "$stamp" ] || { echo "$me: $name: no finished chroot in $dir" >&2; exit 1; }
    cat "$stamp"
    ;;
  path) echo "$dir" ;;
  remove)
    lock -x
    remove_dir "$dir"
    rm -f "$log"
    ;;
  __install) install_inside ;;
  __probe)
    trap 'unmount_below "$dir" || true' EXIT
    trap 'exit 130' INT
    trap 'exit 143' TERM
    mount --bind /proc "$dir/proc"
    mount --rbind /dev "$dir/dev"
    mount --make-rslave "$dir/dev"
    probe_blender
    ;;
  __run) run_inside "$@" ;;
  *) usage ;;
esac
