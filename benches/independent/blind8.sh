#!/usr/bin/env bash
# The eighth blind round (session 12): eight recordings made by a helper
# with the truth sealed (two kinds new to record.py: `ripple`, `xtalk_tau`),
# then diagnosed. Re-records them with Pinocchio and prints each diagnosis.
# Opt-in, like rehearse.sh; see README.md for what each case hides and what
# the diagnosis found.
#
#   PYTHON=../pin-build/venv/bin/python benches/independent/blind8.sh [OUT_DIR]
set -euo pipefail
cd "$(dirname "$0")/../.."
PY=${PYTHON:-python3}
OUT=${1:-target/blind8}
mkdir -p "$OUT"
cargo build --release -q
SYLVA=target/release/sylva
REC=benches/independent/record.py
for m in feric8 feric5 feric3; do
  "$SYLVA" export urdf "$m" --output "$OUT/$m.urdf"
done
# case 3: the boom 0.2 m longer (the stick pivot 5.4 m out instead of 5.2)
sed 's|<origin xyz="5.2 0 0" rpy="0 0 -1.0297442586766545"/>|<origin xyz="5.4 0 0" rpy="0 0 -1.0297442586766545"/>|' \
  "$OUT/feric3.urdf" > "$OUT/feric3_case3.urdf"
cmp -s "$OUT/feric3.urdf" "$OUT/feric3_case3.urdf" && { echo "case 3: the stick origin was not found" >&2; exit 1; }
cases=(
  "1|feric8|feric8.urdf --duration 30 --rate 250 --noise-q 5e-5 --noise-tau 0.005 --seed 101 --trajectory-seed 53 --effect stribeck:stick:1800:3500:0.05"
  "2|feric5|feric5.urdf --duration 18 --rate 400 --noise-q 3e-5 --noise-tau 0.003 --seed 202 --trajectory-seed 59"
  "3|feric3|feric3_case3.urdf --duration 25 --rate 120 --noise-q 7e-5 --noise-tau 0.005 --seed 303 --trajectory-seed 61 --effect quad:stick:12000"
  "4|feric8|feric8.urdf --duration 35 --rate 200 --noise-q 4e-5 --noise-tau 0.004 --seed 404 --trajectory-seed 113 --effect tyre:1.8:-1.1:0.6 --effect basedamp:roll:2.5 --effect offset_q:boom:0.008"
  "5|feric5|feric5.urdf --duration 20 --rate 300 --noise-q 2e-5 --noise-tau 0.002 --seed 505 --trajectory-seed 71 --effect ripple:swing:2500:0.2:0.7"
  "6|feric8|feric8.urdf --duration 15 --rate 500 --noise-q 2.5e-5 --noise-tau 0.003 --seed 606 --trajectory-seed 73 --effect lowpass_tau:0.008"
  "7|feric3|feric3.urdf --duration 40 --rate 100 --noise-q 1e-4 --noise-tau 0.008 --seed 707 --trajectory-seed 79 --effect xtalk_tau:boom:stick:0.04 --effect coulomb:swing:1800"
  "8|feric8|feric8.urdf --duration 22 --rate 150 --noise-q 6e-5 --noise-tau 0.006 --seed 808 --trajectory-seed 83 --effect posfric:stick:2000:5000"
)
for c in "${cases[@]}"; do
  IFS='|' read -r n model args <<< "$c"
  urdf=${args%% *}
  rest=${args#* }
  # shellcheck disable=SC2086
  "$PY" "$REC" "$OUT/$urdf" $rest --out "$OUT/case$n.csv" --header "# blind rehearsal round 8, case $n" > /dev/null
  echo "=== case $n ($model: $rest)"
  "$SYLVA" diagnose "$model" "$OUT/case$n.csv" --out "$OUT/case$n" | grep -v '^note' | sed -n '2,/^ coordinate/p' | sed '$d'
done
