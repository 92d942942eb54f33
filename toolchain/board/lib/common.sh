# shellcheck shell=bash
# toolchain/board/lib/common.sh - sourced by board.sh: messages, usage errors, host packages.
# Uses PROG (board.sh).

VERBOSE=0
APT_UPDATED=0

set_verbose() { VERBOSE=1; }

die() { printf '%s: error: %s\n' "$PROG" "$*" >&2; exit 1; }
warn() { printf '%s: %s\n' "$PROG" "$*" >&2; }
info() { if ((VERBOSE)); then printf '%s: %s\n' "$PROG" "$*" >&2; fi; }

usage_error() { printf '%s: %s\n(see %s --help)\n' "$PROG" "$*" "$PROG" >&2; exit 2; }

# Host packages: install what is missing with apt-get (no-op when everything is there).
need_cmds() {
  # args: command=package ...
  local pair cmd pkg missing=()
  for pair in "$@"; do
    cmd=${pair%%=*}; pkg=${pair#*=}
    if ! command -v "$cmd" >/dev/null 2>&1; then missing+=("$pkg"); fi
  done
  ((${#missing[@]})) || return 0
  # de-duplicate
  mapfile -t missing < <(printf '%s\n' "${missing[@]}" | sort -u)
  if [[ $(id -u) != 0 ]]; then
    die "missing host packages: ${missing[*]} (run as root so that $PROG can apt-get install them, or install them yourself)"
  fi
  command -v apt-get >/dev/null 2>&1 || die "missing host packages ${missing[*]} and no apt-get to install them"
  warn "installing host packages: ${missing[*]}"
  if ((!APT_UPDATED)); then
    apt-get update -qq >&2 || die "apt-get update failed (network? sources?)"
    APT_UPDATED=1
  fi
  DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends "${missing[@]}" >&2 \
    || die "apt-get install ${missing[*]} failed"
  for pair in "$@"; do
    command -v "${pair%%=*}" >/dev/null 2>&1 || die "'${pair%%=*}' still missing after installing ${pair#*=}"
  done
}

stamp_get() { sed -n "/^$2=/{s/^$2=//p;q}" "$1"; }
