#!/usr/bin/env bash
# Rehearses `sylva diagnose` on data from an independent engine (Pinocchio):
# one recording per hidden effect, then the diagnosis of the nominal feric8
# against it. Opt-in (needs a Python with pinocchio, e.g. the venv that
# ../shared/pinocchio-bench/build.sh makes); the project's tests do not use it.
#
#   PYTHON=../pin-build/venv/bin/python benches/independent/rehearse.sh [OUT_DIR]
set -euo pipefail
cd "$(dirname "$0")/../.."
PY=${PYTHON:-python3}
OUT=${1:-target/independent}
mkdir -p "$OUT"
cargo build --release -q
SYLVA=target/release/sylva
"$SYLVA" export urdf feric8 --output "$OUT/feric8.urdf"
cases=(
  "nominal|"
  "boom_friction|--effect coulomb:boom:3000 --effect viscous:boom:20000"
  "head_payload|--effect payload:head:500:1.6,0.3,0"
  "roll_10deg|--effect slope:10:0"
  "swing_armature|--effect armature:swing:5000"
  "base_stiffness|--effect stiffness:bounce:0.77 --effect stiffness:pitch:0.77 --effect stiffness:roll:0.77"
  "boom_sensor_offset|--effect offset_q:boom:0.02"
  "pin_damping|--effect viscous:pin:800 --trajectory-seed 3"
  "boom_mass|--effect payload:boom:150:2.4,0.15,0 --trajectory-seed 4"
  "three_at_once|--effect coulomb:stick:2000 --effect slope:0:3 --effect armature:boom:3000 --trajectory-seed 5"
  "boom_tau_gain|--effect scale_tau:boom:1.05"
  "tau_delay_5ms|--effect delay_tau:0.005"
  "swing_backlash|--effect backlash:swing:0.01"
  "boom_quadratic_damping|--effect quad:boom:2.3e5 --trajectory-seed 9"
  "progressive_pitch|--effect progstiff:pitch:100 --trajectory-seed 6"
  "stick_stribeck|--effect stribeck:stick:2300:4348:0.013"
  "base_damping|--effect basedamp:bounce:1.46 --effect basedamp:pitch:1.46 --effect basedamp:roll:1.46"
  "boom_stroke_friction|--effect posfric:boom:5510:-1.12e4"
  "stick_link_heavier|--effect linkmass:stick:1.15:0.12,0.02,0"
  "soft_tyre|--effect tyre:1.8:-1.1:0.7 --trajectory-seed 7"
  "stick_load_friction|--effect loadfric:stick:700:0.03"
  "tau_lowpass_16ms|--effect lowpass_tau:0.016"
  "swing_drive_compliance|--effect flex:swing:4.0e7:2.0e4:180 --effect viscous:boom:15000"
  "chassis_payload|--effect payload:roll:1500:-1.5,0.3,0.5 --trajectory-seed 8"
  "gravity_0.98|--effect gravity:0.98 --trajectory-seed 11"
  "boom_gain_head_payload|--effect scale_tau:boom:0.988 --effect payload:head:577:0.9,0.1,0"
)
for c in "${cases[@]}"; do
  name=${c%%|*}
  args=${c#*|}
  # shellcheck disable=SC2086
  "$PY" benches/independent/record.py "$OUT/feric8.urdf" --out "$OUT/$name.csv" --duration 20 $args > /dev/null
  echo "=== $name ($args)"
  "$SYLVA" diagnose feric8 "$OUT/$name.csv" --out "$OUT/$name" | grep -v '^note' | sed -n '2,/^ coordinate/p' | sed '$d'
done
