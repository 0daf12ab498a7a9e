#!/usr/bin/env bash
# Reading speed of cg against what users run today, on the same files, in one run:
#   LAMMPS dump (2048 atoms x 2000 frames, x and v) : cg info --check  vs  MDAnalysis DumpReader
#   trr (the same frames, x and v)                   : cg info --check  vs  MDAnalysis TRRReader
#   xtc (the same frames)                            : cg info --check  vs  gmx check -f
# Each figure is the median of 3 runs with the file in the page cache (read once first).
# usage: bench/io.sh [DATA_DIR]        (default /tmp/cg-bench; files are made once, ~1 min)
set -euo pipefail
cd "$(dirname "$0")/.."
dir=${1:-/tmp/cg-bench}
mkdir -p "$dir"
source bench/common.sh
dump=$dir/lj2000.dump trr=$dir/lj2000.trr xtc=$dir/lj2000.xtc
if [[ ! -s $dump ]]; then
  lmp -var every 1 -var steps 1999 -var out "$dump" -in bench/in.bench-lj -log none -screen none
fi
[[ -s $trr ]] || /usr/bin/python3 bench/make_io_data.py "$dump" "$trr"
[[ -s $xtc ]] || GMX_MAXBACKUP=-1 gmx -quiet trjconv -f "$trr" -o "$xtc" <<<"0" >/dev/null 2>&1


printf '%-6s %8s %10s %12s  %-12s %10s %8s\n' file MB "cg (s)" "cg 1 thread" peer "peer (s)" ratio
for f in "$dump:MDAnalysis:/usr/bin/python3 bench/mdanalysis_read.py $dump" \
         "$trr:MDAnalysis:/usr/bin/python3 bench/mdanalysis_read.py $trr $dir/lj2000.gro" \
         "$xtc:gmx check:gmx -quiet check -f $xtc"; do
  IFS=: read -r file peer cmd <<<"$f"
  cat "$file" >/dev/null
  if [[ $file == *.trr && ! -s $dir/lj2000.gro ]]; then
    /usr/bin/python3 -W ignore -c "import MDAnalysis as m; u=m.Universe('$dump', format='LAMMPSDUMP', topology_format='LAMMPSDUMP'); u.atoms.write('$dir/lj2000.gro')" 2>/dev/null
  fi
  tc=$(time3 "$cg" info --check -q "$file")
  t1=$(OMP_NUM_THREADS=1 time3 "$cg" info --check -q "$file")
  # shellcheck disable=SC2086
  tp=$(time3 $cmd)
  mb=$(( $(stat -c %s "$file") / 1000000 ))
  printf '%-6s %8s %10.3f %12.3f  %-12s %10.3f %7.1fx\n' "${file##*.}" "$mb" "$tc" "$t1" "$peer" "$tp" "$(awk "BEGIN{print $tp / $tc}")"
done
echo "ratio = peer / cg with $(nproc) threads; warm page cache; $(date -u +%F), $(lscpu | sed -n 's/Model name: *//p')"
if [[ -x /usr/bin/time ]]; then # memory must not grow with the number of frames
  head -c $(( $(stat -c %s "$dump") / 4 )) "$dump" >"$dir/quarter.dump"
  for f in "$dir/quarter.dump" "$dump"; do
    echo "peak resident memory of cg info --check on $(( $(stat -c %s "$f") / 1000000 )) MB of dump:" \
         "$(/usr/bin/time -f %M "$cg" info --check -q "$f" 2>&1 >/dev/null | tail -1) KB"
  done
  rm -f "$dir/quarter.dump"
fi

