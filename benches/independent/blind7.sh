#!/usr/bin/env bash
# The seventh blind round (session 10): eight recordings made by a helper
# with the truth sealed, then diagnosed. Re-records them with Pinocchio and
# prints each diagnosis. Opt-in, like rehearse.sh; see README.md for what
# each case hides and what the diagnosis found.
#
#   PYTHON=../pin-build/venv/bin/python benches/independent/blind7.sh [OUT_DIR]
set -euo pipefail
cd "$(dirname "$0")/../.."
PY=${PYTHON:-python3}
OUT=${1:-target/blind7}
mkdir -p "$OUT"
cargo build --release -q
SYLVA=target/release/sylva
REC=benches/independent/record.py
for m in feric8 feric5 feric3; do
  "$SYLVA" export urdf "$m" --output "$OUT/$m.urdf"
done
# case 3: the stick 0.3 m longer (the pin joint 5.3 m out instead of 5.0)
sed 's|<origin xyz="5 0 0" rpy="0 0 -1.5009831567151235"/>|<origin xyz="5.3 0 0" rpy="0 0 -1.5009831567151235"/>|' \
  "$OUT/feric8.urdf" > "$OUT/feric8_case3.urdf"
cmp -s "$OUT/feric8.urdf" "$OUT/feric8_case3.urdf" && { echo "case 3: the pin origin was not found" >&2; exit 1; }
cases=(
  "1|feric8|feric8.urdf --duration 30 --rate 250 --noise-q 3e-5 --noise-tau 0.004 --seed 11 --trajectory-seed 21 --effect asymcoulomb:boom:4500:1500 --effect gainslope_tau:stick:0.05"
  "2|feric5|feric5.urdf --duration 20 --rate 100 --noise-q 8e-5 --noise-tau 0.008 --seed 5 --trajectory-seed 13"
  "3|feric8|feric8_case3.urdf --duration 15 --rate 400 --noise-q 1.5e-5 --noise-tau 0.0015 --seed 31 --trajectory-seed 17 --effect viscous:swing:12000"
  "4|feric3|feric3.urdf --duration 35 --rate 150 --noise-q 5e-5 --noise-tau 0.006 --seed 41 --trajectory-seed 23 --effect jspring:boom:8e4:-0.25 --effect drift_tau:stick:600:40"
  "5|feric8|feric8.urdf --duration 40 --rate 100 --noise-q 1e-4 --noise-tau 0.01 --seed 51 --trajectory-seed 29 --effect payload_step:head:450:1.2,0,0:17:0.8 --effect tyre:-1.8:1.1:0.75 --effect coulomb:swing:2500"
  "6|feric5|feric5.urdf --duration 12 --rate 500 --noise-q 2e-5 --noise-tau 0.002 --seed 61 --trajectory-seed 37 --effect mount:1.2:-0.8"
  "7|feric8|feric8.urdf --duration 22 --rate 300 --noise-q 4e-5 --noise-tau 0.003 --seed 71 --trajectory-seed 41 --effect asymviscous:stick:20000:7000 --effect loadfric:boom:900:0.015 --effect delay_q:0.004"
  "8|feric5|feric5.urdf --duration 28 --rate 200 --noise-q 6e-5 --noise-tau 0.005 --seed 81 --trajectory-seed 43 --effect scale_q:boom:0.985 --effect offset_q:stick:-0.012"
)
for c in "${cases[@]}"; do
  IFS='|' read -r n model args <<< "$c"
  urdf=${args%% *}
  rest=${args#* }
  # shellcheck disable=SC2086
  "$PY" "$REC" "$OUT/$urdf" $rest --out "$OUT/case$n.csv" --header "# blind rehearsal round 7, case $n" > /dev/null
  echo "=== case $n ($model: $rest)"
  "$SYLVA" diagnose "$model" "$OUT/case$n.csv" --out "$OUT/case$n" | grep -v '^note' | sed -n '2,/^ coordinate/p' | sed '$d'
done
