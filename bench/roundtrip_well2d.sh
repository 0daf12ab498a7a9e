#!/bin/bash
# Round trip (a) in 2-D, issue 15: Langevin particles in the plane in real LAMMPS
# (bench/in.roundtrip-well2d: U(x, y) = (x^2 - 1)^2 + 2 (y - x/2)^2, D = 0.01 on both axes), X = (x, y)
# -> the 2-D histogram (cg omega), the Kramers-Moyal tensor (cg km) and the drift (cg drift) ->
# cg model (the n-D model) -> cg sde -> the same measurements on the MD and on the model: the 2-D
# histogram bin by bin, the correlation time of x, the rates between the wells (x < -0.5, x > 0.5)
# and the fraction of time in the left one. Prints a markdown table (docs/roundtrips.md) and the cost
# of each: LAMMPS's and the SDE's seconds per particle and unit of time.
# Usage: bench/roundtrip_well2d.sh [PARTICLES] [TIME] [WALKERS]   (defaults 64 2000 256: ~1 min)
# Needs lmp (scripts/setup.sh --test).
set -euo pipefail
cd "$(dirname "$0")/.."
source bench/common.sh
n=${1:-64} T=${2:-2000} walkers=${3:-256}
work=$(mktemp -d /tmp/cg-roundtrip2d.XXXXXX)
if [[ -n ${KEEP:-} ]]; then echo "work folder: $work" >&2; else trap 'rm -rf "$work"' EXIT; fi
now() { date +%s.%N; }
t0=$(now)
lmp -var n "$n" -var steps $((T * 500)) -var seed 4243 -var out "$work/md.dump" \
    -in bench/in.roundtrip-well2d -log none -screen none
t_md=$(awk "BEGIN{print $(now) - $t0}")
var=(--var position --components xy --timestep 0.002)
grid=(--range=-2:2 --range=-2:2)
t0=$(now)
$cg omega "$work/md.dump" "${var[@]}" --bins 24 --bins 20 "${grid[@]}" -o "$work/hist" -q >/dev/null
$cg km "$work/md.dump" "${var[@]}" --bins 12 --bins 10 "${grid[@]}" --lags 20,30,40 -o "$work/km" -q >/dev/null
$cg drift "$work/md.dump" "${var[@]}" --bins 12 --bins 10 "${grid[@]}" -o "$work/drift" -q >/dev/null
$cg model "$work/hist.h5" "$work/km.h5" "$work/drift.h5" -o "$work/model" -q >/dev/null
t_est=$(awk "BEGIN{print $(now) - $t0}")
t0=$(now)
$cg sde "$work/model.h5" --walkers "$walkers" --time "$T" --frame-time 0.1 --seed 7 --threads 1 -o "$work/sde" -q \
    --json >"$work/sde.json"
t_sde=$(awk "BEGIN{print $(now) - $t0}")
$cg omega "$work/sde.h5md" --var position --components xy --bins 24 --bins 20 "${grid[@]}" \
    -o "$work/sde-hist" -q >/dev/null
kin=(--components x --states -0.5,0.5 --window 50 --json -q)
$cg kinetics "$work/md.dump" --timestep 0.002 "${kin[@]}" >"$work/md.kin.json"
$cg kinetics "$work/sde.h5md" "${kin[@]}" >"$work/sde.kin.json"
/usr/bin/python3 - "$work" "$n" "$T" "$walkers" "$t_md" "$t_est" "$t_sde" <<'PY'
import csv, json, math, sys
work, n, T, walkers, t_md, t_est, t_sde = sys.argv[1], int(sys.argv[2]), float(sys.argv[3]), int(sys.argv[4]), *map(float, sys.argv[5:8])
model = json.load(open(f"{work}/sde.json"))
info = {}
for line in open(f"{work}/model.report.txt"):
    if line.strip().startswith(("D_fit:", "F_fit:", "v_from:")):
        k, v = line.strip().split(":", 1)
        info[k] = v.strip()
rows = lambda p: list(csv.DictReader(open(p)))
a, b = rows(f"{work}/hist.histogram.csv"), rows(f"{work}/sde-hist.histogram.csv")
z2 = [(float(p["density"]) - float(q["density"])) ** 2 / (float(p["density_error"]) ** 2 + float(q["density_error"]) ** 2)
      for p, q in zip(a, b) if int(p["count"]) > 20 and int(q["count"]) > 20]
md = json.load(open(f"{work}/md.kin.json"))["results"][0]["scalars"]
sd = json.load(open(f"{work}/sde.kin.json"))["results"][0]["scalars"]
print(f"MD: {n} particles x {T:g} tau in LAMMPS; model: {walkers} walkers x {T:g}; frames every 0.1\n")
print("| observable | MD | 2-D model | model / MD |\n|---|---|---|---|")
for key, name in (("tau", "correlation time of x (window 50)"), ("rate_AB", "rate left -> right"),
                  ("rate_BA", "rate right -> left"), ("fraction_A", "fraction of time left"), ("variance", "variance of x")):
    p, ep, q, eq = sd[key], sd.get(key + "_error"), md[key], md.get(key + "_error")
    fmt = lambda v, e: f"{v:.4g} ± {e:.2g}" if e is not None else f"{v:.4g}"
    ratio = p / q
    er = ratio * math.hypot((ep or 0) / p, (eq or 0) / q)
    print(f"| {name} | {fmt(q, eq)} | {fmt(p, ep)} | {ratio:.3f} ± {er:.3f} |")
print(f"| 2-D histogram, chi2 per bin (model vs MD) | | {sum(z2) / len(z2):.3f} over {len(z2)} bins | |")
print()
md_cost = t_md / (n * T)
sde_cost = model["seconds"] / (walkers * T)
print(f"cost per particle and unit time: LAMMPS {md_cost:.3g} s, SDE {sde_cost:.3g} s "
      f"({md_cost / sde_cost:.0f} times cheaper; SDE step {model['dt']:.3g}, "
      f"{model['walker_steps_per_second']:.3g} walker-steps/s); estimators and model {t_est:.1f} s")
for k, v in info.items():
    print(f"- {k}: {v}")
PY
