# Shared by the bench scripts (source it after `cd` to the repository root): the cg binary, and
# wall-clock timing as the median of three runs.
# CG=PATH runs another binary (a copy, so that a rebuild does not change it under a running bench).
cg=${CG:-build/release/tools/cg}
[[ -x $cg ]] || { echo "build first: scripts/setup.sh" >&2; exit 1; }
median() { sort -g | sed -n 2p; }
seconds() { # command... -> wall seconds
  local t0 t1; t0=$(date +%s.%N); "$@" >/dev/null 2>&1; t1=$(date +%s.%N); awk "BEGIN{print $t1 - $t0}"; }
time3() { for _ in 1 2 3; do seconds "$@"; done | median; }
