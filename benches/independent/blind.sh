#!/usr/bin/env bash
# Re-records the cases of a blind round (recordings a helper made with the
# truth sealed) with Pinocchio and prints each diagnosis. The cases are in
# blindN.cases; see README.md for what each hides and what was found.
# Opt-in, like rehearse.sh.
#
#   PYTHON=../pin-build/venv/bin/python benches/independent/blind.sh 8 [OUT_DIR]
set -euo pipefail
cd "$(dirname "$0")/../.."
ROUND=${1:?usage: blind.sh ROUND [OUT_DIR] (ROUND: a blindROUND.cases file here)}
CASES=benches/independent/blind$ROUND.cases
[[ -f $CASES ]] || { echo "blind.sh: no $CASES" >&2; exit 1; }
exports=()
edits=()
cases=()
# shellcheck source=/dev/null
source "$CASES"
PY=${PYTHON:-python3}
OUT=${2:-target/blind$ROUND}
mkdir -p "$OUT"
cargo build --release -q
SYLVA=target/release/sylva
REC=benches/independent/record.py
for m in feric8 feric5 feric3; do
  "$SYLVA" export urdf "$m" --output "$OUT/$m.urdf"
done
for x in "${exports[@]}"; do
  IFS='|' read -r name toml <<< "$x"
  "$SYLVA" export urdf "$toml" --output "$OUT/$name.urdf"
done
for e in "${edits[@]}"; do
  IFS='|' read -r from to expr what <<< "$e"
  sed "$expr" "$OUT/$from" > "$OUT/$to"
  cmp -s "$OUT/$from" "$OUT/$to" && { echo "blind.sh: $what: the edit changed nothing" >&2; exit 1; }
done
for c in "${cases[@]}"; do
  IFS='|' read -r n model args <<< "$c"
  urdf=${args%% *}
  rest=${args#* }
  # shellcheck disable=SC2086
  "$PY" "$REC" "$OUT/$urdf" $rest --out "$OUT/case$n.csv" \
    --header "# blind rehearsal round $ROUND, case $n" > /dev/null
  echo "=== case $n ($model: $rest)"
  "$SYLVA" diagnose "$model" "$OUT/case$n.csv" --out "$OUT/case$n" \
    | grep -v '^note' | sed -n '2,/^ coordinate/p' | sed '$d'
done
