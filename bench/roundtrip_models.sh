# Shared by the round-trip benches (source it after the MD's analysis): for each D(x) source,
# the model (cg model), its SDE (cg sde, frames every 0.025 as the MD's), the same kinetics as
# the MD's (cg kinetics over the MD's window), and DRAWS models drawn from the fit's errors
# (default 8), each run by a quarter of the walkers, whose spread the table adds to the model's
# errors; then the plots of the MD against the models (out/roundtrip-CASE.compare-*.png) and the
# table (bench/roundtrip_table.py).
# Needs: cg, work (with md.h5, md-kin.h5, md.kin.json), walkers, states (array), now().
# Usage: roundtrip_models CASE REPLICAS MD_TIME SDE_TIME T_MD T_EST SOURCE...
roundtrip_models() {
  local case=$1 replicas=$2 md_time=$3 sde_time=$4 t_md=$5 t_est=$6
  shift 6
  local window rows="" labels="" plots=() draws=${DRAWS:-8} d k t0 t_sde
  window=$(/usr/bin/python3 -c "import json,sys; print(json.load(open(sys.argv[1]))['results'][0]['scalars']['window'])" "$work/md.kin.json")
  for d in "$@"; do
    # A D(x) with no usable bin makes no model: the table says why.
    if ! $cg model "$work/md.h5" --diffusion "$d" -o "$work/model-$d" -q >/dev/null \
         2>"$work/model-$d.err"; then
      rows="$rows $d:none"
      continue
    fi
    t0=$(now)
    $cg sde "$work/model-$d.h5" --walkers "$walkers" --time "$sde_time" --frame-time 0.025 \
        --seed 7 --threads 1 -o "$work/sde-$d" -q >/dev/null
    t_sde=$(awk "BEGIN{print $(now) - $t0}")
    $cg kinetics "$work/sde-$d.h5md" --components x "${states[@]}" --window "$window" --json -q \
        -o "$work/sde-$d-kin" >"$work/sde-$d.kin.json"
    if [[ -n ${omega_bins:-} ]]; then
      $cg omega "$work/sde-$d.h5md" --components x "${omega_bins[@]}" --json -q \
          >"$work/sde-$d-omega.json"
    fi
    for ((k = 1; k <= draws; k++)); do
      $cg model "$work/md.h5" --diffusion "$d" --draw $k -o "$work/draw" -q >/dev/null
      $cg sde "$work/draw.h5" --walkers $((walkers / 4)) --time "$sde_time" --frame-time 0.025 \
          --seed $((100 + k)) --threads 1 -o "$work/sde-draw" -q >/dev/null
      $cg kinetics "$work/sde-draw.h5md" --components x "${states[@]}" --window "$window" \
          --json -q >"$work/sde-$d-draw$k.kin.json"
    done
    rm -f "$work/sde-draw.h5md"
    rows="$rows $d:$t_sde"
    plots+=("$work/model-$d.h5" "$work/sde-$d-kin.h5")
    labels="$labels,$d model,$d model"
  done
  mkdir -p out
  $cg plot "$work/md.h5" "$work/md-kin.h5" "${plots[@]}" --labels "MD,MD$labels" \
      -o "out/roundtrip-$case" --format png -q >/dev/null
  # shellcheck disable=SC2086
  /usr/bin/python3 bench/roundtrip_table.py "$case" "$work" "$replicas" "$md_time" "$walkers" \
      "$t_md" "$t_est" $rows
}
