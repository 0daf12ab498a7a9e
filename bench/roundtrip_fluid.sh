#!/usr/bin/env bash
# Round trip (c) of docs/roundtrips.md: an LJ fluid (rho* = 0.8, T* = 1.5) -> its equation of
# state from 48 MD state points, eta and kappa by Green-Kubo -> an SDPD scene (cg fluid) ->
# cg simulate -> the same measurements on both (cg modes, cg kinetics on cell fields) -> the
# table (bench/roundtrip_fluid_table.py).
# usage: bench/roundtrip_fluid.sh [DIR]    (default /tmp/cg-roundtrip-fluid; the MD is kept there
# and rerun only when missing; STEPS=N sets the MD's length, default 200000, 1000 tau; JOBS=N
# runs N state points, MD ranks and SDPD runs at once, default 2)
set -euo pipefail
cd "$(dirname "$0")/.."
source bench/common.sh
work=${1:-/tmp/cg-roundtrip-fluid}
steps=${STEPS:-200000}
start=$(date +%s.%N)
mkdir -p "$work"
now() { date +%s.%N; }

# 1. The equation of state: 500 atoms at each (rho, T) of a grid that covers the states an SDPD
#    particle of 108 atoms visits (its temperature spreads by 6 %, its density by 2.4 %).
t0=$(now)
state() { # RHO T SEED -> $work/state-SEED.row (one line of states.csv, or none)
  local rho=$1 T=$2 seed=$3 tag=$work/state-$3
  lmp -var rho "$rho" -var T "$T" -var steps 20000 -var seed "$seed" -var out "$tag.ave" \
      -in bench/in.roundtrip-fluid-state -log none -screen none
  # The mean temperature, pressure and energy per atom with their errors (cg kinetics).
  for col in v_t v_p v_e; do
    $cg kinetics "$tag.ave" --column $col --json -q >"$tag-$col.json"
  done
  /usr/bin/python3 - "$rho" "$tag" >"$tag.row" <<'PY' || true
import json, sys
rho, tag = sys.argv[1], sys.argv[2]
s = {c: json.load(open(f"{tag}-{c}.json"))["results"][0]["scalars"] for c in ("v_t", "v_p", "v_e")}
# NVE: e is constant but for a slow drift (its error may be missing, and does not matter).
if any(s[c].get("mean_error") is None for c in ("v_t", "v_p")):  # T or P did not settle
    sys.exit(f"state rho = {rho}, T = {s['v_t']['mean']}: no error of the means, left out")
print(f"{rho},{s['v_t']['mean']:.6g},{s['v_t']['mean_error']:.3g},{s['v_p']['mean']:.6g},{s['v_p']['mean_error']:.3g},"
      f"{s['v_e']['mean']:.7g},{s['v_e']['mean_error'] or 0:.3g}")
PY
  rm -f "$tag.ave" "$tag"-v_*.json
}
if [[ ! -s $work/states.csv ]]; then
  # Two state points at a time (the machine's cores), written in the grid's order.
  seed=100 seeds=() pids=()
  for rho in 0.68 0.72 0.76 0.80 0.84 0.88 0.92; do
    for T in 1.0 1.2 1.4 1.6 1.8 2.0 2.2; do
      seed=$((seed + 1))
      # fcc at rho 0.92 does not melt at T = 1 (P 2.4 against 6.2 at T = 1.2, a crystal's
      # energy): a solid among liquids, which no smooth s(e, rho) fits.
      [[ $rho == 0.92 && $T == 1.0 ]] && continue
      state $rho $T $seed &
      seeds+=("$seed") pids+=($!)
      if (( ${#pids[@]} == ${JOBS:-2} )); then for p in "${pids[@]}"; do wait "$p"; done; pids=(); fi
    done
  done
  for p in "${pids[@]}"; do wait "$p"; done
  { echo "rho,T,T_error,P,P_error,e,e_error"; for k in "${seeds[@]}"; do cat "$work/state-$k.row"; done; } \
      >"$work/states.tmp"
  rm -f "$work"/state-*.row
  mv "$work/states.tmp" "$work/states.csv"
fi
t_states=$(awk "BEGIN{print $(now) - $t0}")
echo "states: $t_states s"

# 2. The MD: 4000 atoms for STEPS steps (pressure tensor and heat flux every step, x, v and the
#    per-atom energy every 40).
t0=$(now)
if ! grep -q "Total wall time" "$work/log.lammps" 2>/dev/null; then
  # On two MPI ranks where mpirun is there (Debian's LAMMPS is built with OpenMPI): 1.9 times
  # faster for these 4000 atoms.
  mpi=()
  if command -v mpirun >/dev/null; then
    mpi=(env OMPI_ALLOW_RUN_AS_ROOT=1 OMPI_ALLOW_RUN_AS_ROOT_CONFIRM=1 mpirun -np "${JOBS:-2}")
  fi
  "${mpi[@]}" lmp -var steps "$steps" -var seed 9091 -var dir "$work" -in bench/in.roundtrip-fluid \
      -log "$work/log.lammps" -screen none
fi
t_md=$(grep "Loop time" "$work/log.lammps" | tail -1 | awk '{print $4 * $6}')   # core-seconds
L=17.0997 V=5000 dt=0.005   # fcc 10^3 at rho 0.8: (4000 / 0.8)^(1/3)

# 3. What the MD gives: the modes and the temperature (cg modes), eta and kappa (cg gk), and the
#    cell fluctuations (cg kinetics of cell fields, 3 cells per edge).
$cg modes "$work/md.dump" --timestep $dt --mass '*=1' --k 1,2 --json -q -o "$work/md-modes" \
    >"$work/md-modes.json"
T=$(/usr/bin/python3 -c "import json,sys; print(json.load(open(sys.argv[1]))['results'][0]['scalars']['kinetic_temperature'])" "$work/md-modes.json")
press=()
for c in 1 2 3 4 5 6; do press+=(--column "c_press[$c]"); done
$cg gk "$work/pressure.ave" "${press[@]}" --preset viscosity --volume $V --kT "$T" --timestep $dt \
    --max-lag 1000 --json -q -o "$work/md-eta" >"$work/md-eta.json"
$cg gk "$work/heat.ave" --column "c_flux[1]" --column "c_flux[2]" --column "c_flux[3]" \
    --preset thermal-conductivity --heat-flux JV --volume $V --kT "$T" --timestep $dt \
    --max-lag 1000 --json -q -o "$work/md-kappa" >"$work/md-kappa.json"
for f in mass energy; do
  $cg kinetics "$work/md.dump" --timestep $dt --mass '*=1' --var cells --cells 3,3,3 --field $f \
      --energy-column c_pe --json -q >"$work/md-cells-$f.json"
done
t_est=$(awk "BEGIN{print $(now) - $t0}")

# 4. The SDPD model at the MD's state: particles of 108 atoms, 10^3 in a box 3 L (so that its
#    wavenumber 3 is the MD's 1), frames every 0.4, 8000 tau after equilibration; the same
#    scene with Gaussian pair noise for 3000 tau; and 20^3 particles in a box 6 L for 2000 tau
#    (the discretisation: k h halved at the smallest k).
sdpd() { # NAME BOX PARTICLES TIME [NOISE]
  local name=$1 t0
  $cg fluid "$work/states.csv" --density 0.8 --temperature "$T" --eta "$work/md-eta.h5" \
      --kappa "$work/md-kappa.h5" --box "$(awk "BEGIN{print $2 * $L}")" --particles "$3" \
      --frame-time 0.4 --time "$4" --json -q -o "$work/$name" >"$work/$name.json"
  [[ -n ${5:-} ]] && sed -i "s/^fluctuations = true$/fluctuations = true\nnoise = \"$5\"/" \
      "$work/$name.toml"
  # Calibration, 300 tau: the energy a start from Maxwell velocities conserves sets T, so the
  # start's temperature is scaled by the ratio it missed by. (The background pressure stays the
  # equation of state's: raised by the run's residual P - P_b, 0.3, the particles' net pressure
  # turned negative, they clumped, and the density fluctuations doubled.)
  $cg simulate "$work/$name.toml" --threads 1 -o "$work/$name-cal" -q \
      --steps "$(awk -v dt="$(sed -n 's/^dt = //p' "$work/$name.toml")" \
                   -v eq="$(sed -n 's/^equilibrate = //p' "$work/$name.toml")" \
                   'BEGIN{print eq + int(300 / dt)}')"
  /usr/bin/python3 - "$work/$name" "$T" <<'PY'
import re, sys
import numpy as np
prefix, T = sys.argv[1], float(sys.argv[2])
th = np.genfromtxt(prefix + "-cal.thermo.csv", delimiter=",", names=True)
scene = open(prefix + ".toml").read()
t0 = float(re.search(r"^temperature = (\S+)$", scene, re.M).group(1))
t1 = t0 * T / th["kinetic_temperature"].mean()
scene = re.sub(r"^temperature = \S+$", f"temperature = {t1:.10g}", scene, flags=re.M)
open(prefix + ".toml", "w").write(scene)
print(f"{prefix}: start at T = {t1:.6g} (the input {t0:.6g} settled at {th['kinetic_temperature'].mean():.6g})")
PY
  t0=$(now)
  $cg simulate "$work/$name.toml" --threads 1 -o "$work/$name-run" -q
  awk "BEGIN{print $(now) - $t0}" >"$work/$name.seconds"
  $cg modes "$work/$name-run.h5md" --k "$6" --json -q -o "$work/$name-modes" \
      >"$work/$name-modes.json"
  for f in mass energy; do
    $cg kinetics "$work/$name-run.h5md" --var cells --cells 3,3,3 --field $f \
        --energy-column internal_energy --json -q >"$work/$name-cells-$f.json"
  done
}
# The three runs on two cores: the long one beside the two shorter ones.
sdpd fluid 3 10 "${SDPD_TIME:-8000}" "" 1,3 &
p1=$!
{ sdpd fluid-gauss 3 10 "${SDPD_GAUSS_TIME:-3000}" gaussian 1,3
  sdpd fluid-big 6 20 "${SDPD_BIG_TIME:-2000}" "" 1,2,6; } &
p2=$!
wait "$p1"; wait "$p2"
mkdir -p out
$cg plot "$work/md-modes.h5" "$work/fluid-modes.h5" "$work/fluid-big-modes.h5" \
    --labels "MD,SDPD 10^3,SDPD 20^3" --format png -o out/roundtrip-fluid -q >/dev/null
/usr/bin/python3 bench/roundtrip_fluid_table.py "$work" "$t_md" "$steps"
echo "the whole bench: $(awk "BEGIN{printf \"%.0f\", $(date +%s.%N) - $start}") s (states and MD kept in $work are not rerun)"
