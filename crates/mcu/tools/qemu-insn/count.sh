#!/usr/bin/env bash
# Counts the guest instructions between two marker functions of a
# Cortex-M ELF under QEMU, with the TCG plugin beside this script (built
# here into $QEMU_INSN_DIR, default target/qemu-insn, if it is missing or
# older than its source).
#
#   count.sh ELF BEGIN END [MACHINE [HIST]] [-- QEMU ARGS...]
#
# prints `insn_count #K: C insns` for every BEGIN..END pair the run goes
# through (MACHINE: mps2-an386, the default, or netduinoplus2) and, with
# HIST = a pair's number, that pair's instructions per function,
# `insn_fn C NAME`, most first. QEMU's own output (semihosting) goes to
# $QEMU_STDOUT (default: none). Fails (exit 2) when the plugin cannot be
# built, a symbol is missing, or QEMU runs no plugin.
set -euo pipefail
here="$(cd "$(dirname "$0")" && pwd)"
elf="$1" begin="$2" end="$3"; shift 3
machine=mps2-an386 hist=-1
if [ $# -gt 0 ] && [ "$1" != -- ]; then machine="$1"; shift; fi
if [ $# -gt 0 ] && [ "$1" != -- ]; then hist="$1"; shift; fi
[ "${1:-}" = -- ] && shift
dir="${QEMU_INSN_DIR:-$here/../../../../target/qemu-insn}"
so="$dir/libinsn_count.so"
if [ ! -f "$so" ] || [ "$here/insn_count.c" -nt "$so" ]; then
  mkdir -p "$dir"
  command -v gcc >/dev/null || { echo "count.sh: gcc is needed to build the QEMU plugin" >&2; exit 2; }
  gcc -O2 -Wall -Wextra -Werror -shared -fPIC -fvisibility=hidden -o "$so" "$here/insn_count.c" \
    || { echo "count.sh: building the QEMU plugin failed" >&2; exit 2; }
fi
nm="$(command -v llvm-nm || command -v arm-none-eabi-nm || true)"
[ -n "$nm" ] || { echo "count.sh: llvm-nm or arm-none-eabi-nm is needed" >&2; exit 2; }
addr() { "$nm" "$elf" | awk -v s="$1" '$3==s{print $1; exit}'; }
b=$(addr "$begin") e=$(addr "$end")
[ -n "$b" ] && [ -n "$e" ] || { echo "count.sh: symbols $begin/$end not found in $elf" >&2; exit 2; }
log=$(mktemp)
trap 'rm -f "$log"' EXIT
cpu=(); [ "$machine" = mps2-an386 ] && cpu=(-cpu cortex-m4)
status=0
timeout "${QEMU_TIMEOUT:-120}" qemu-system-arm -machine "$machine" "${cpu[@]}" -display none -monitor none \
  -semihosting-config enable=on,target=native -d plugin -D "$log" \
  -plugin "$so,begin=0x$b,end=0x$e,hist=$hist" "$@" -kernel "$elf" >"${QEMU_STDOUT:-/dev/null}" || status=$?
grep -q '^insn_count: ' "$log" || { echo "count.sh: QEMU ran no plugin (exit $status)" >&2; cat "$log" >&2; exit 2; }
grep '^insn_count #' "$log" || true
if [ "$hist" -ge 0 ]; then
  # Each address to the function that holds it (symbols sorted by address).
  "$nm" -n "$elf" | awk '$2 ~ /^[tTwW]$/ {print $1, $3}' > "$log.sym"
  grep '^insn_hist ' "$log" | awk -v syms="$log.sym" '
    function hex(x,  i, v) { v = 0; x = tolower(x); sub(/^0x/, "", x)
      for (i = 1; i <= length(x); i++) v = v * 16 + index("0123456789abcdef", substr(x, i, 1)) - 1
      return v }
    BEGIN { while ((getline l < syms) > 0) { split(l, f, " "); n++; a[n] = hex(f[1]); s[n] = f[2] } }
    { pc = hex($2); lo = 1; hi = n; fn = "?";
      while (lo <= hi) { m = int((lo + hi) / 2); if (a[m] <= pc) { fn = s[m]; lo = m + 1 } else hi = m - 1 }
      c[fn] += $3 }
    END { for (k in c) print "insn_fn", c[k], k }' | sort -k2,2nr
  rm -f "$log.sym"
fi
