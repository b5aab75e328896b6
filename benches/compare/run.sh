#!/usr/bin/env bash
# Side-by-side timing of the generated FERIC models and Pinocchio 4.1 on the
# same URDFs, pinned to one core, in one session. Opt-in: nothing else in
# the project runs or needs this. See benches/compare/README.md.
#
# Usage: benches/compare/run.sh [--quick] [--no-native] [--core N]
#   --quick      criterion 0.3 s warm-up + 1 s per function, Pinocchio 5 reps
#   --no-native  skip the `-C target-cpu=native` build of the generated code
#   --core N     CPU to pin both benchmarks to (default 1)
#   --table-only print the tables of the last run again
# Env: PIN_SRC   the Pinocchio benchmark sources (default ../shared/pinocchio-bench)
#      PIN_BUILD where it is built, outside the repository (default ../pin-build)
#      CXX       C++ compiler for Pinocchio (default clang++, then clang++-14)
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/../.." && pwd)"
cd "$ROOT"
PIN_SRC="${PIN_SRC:-$(dirname "$ROOT")/shared/pinocchio-bench}"
PIN_BUILD="${PIN_BUILD:-$(dirname "$ROOT")/pin-build}"
CORE=1
QUICK=0
NATIVE=1
TABLE_ONLY=0
while [ $# -gt 0 ]; do
  case "$1" in
    --quick) QUICK=1 ;;
    --no-native) NATIVE=0 ;;
    --table-only) TABLE_ONLY=1 ;;
    --core) CORE="${2:?--core needs a CPU number}"; shift ;;
    -h|--help) sed -n '2,14p' "$0"; exit 0 ;;
    *) echo "unknown argument: $1 (see --help)" >&2; exit 2 ;;
  esac
  shift
done
OUT="$ROOT/target/compare"
mkdir -p "$OUT"
MODELS=(feric8 feric5 feric3)

step() { printf '\n==> %s\n' "$*" >&2; }
need() { command -v "$1" >/dev/null || { echo "error: \`$1\` not found: $2" >&2; exit 1; }; }
need taskset "install util-linux"
need python3 "needed to read the JSON results"

if [ "$TABLE_ONLY" = 1 ]; then
  [ -d "$OUT/criterion-native" ] || NATIVE=0
else
# --- Pinocchio ---------------------------------------------------------------
if [ ! -x "$PIN_BUILD/bench_pinocchio" ]; then
  [ -f "$PIN_SRC/build.sh" ] || { echo "error: $PIN_SRC/build.sh not found; set PIN_SRC" >&2; exit 1; }
  if [ -z "${CXX:-}" ]; then
    for c in clang++ clang++-14; do command -v "$c" >/dev/null && { export CXX=$c; break; }; done
  fi
  [ -n "${CXX:-}" ] || { echo "error: no clang++ (g++ makes Pinocchio 1.7-2x slower, which would flatter sylva): apt-get install -y clang-14" >&2; exit 1; }
  step "building Pinocchio benchmark with $CXX into $PIN_BUILD"
  bash "$PIN_SRC/build.sh" "$PIN_BUILD"
fi

# computeRNEADerivatives is not in the shared benchmark: a small companion
# built with the same flags, around the shared file (see pinocchio_derivatives.cpp).
DERIV_SRC="$ROOT/benches/compare/pinocchio_derivatives.cpp"
if [ ! -x "$PIN_BUILD/pinocchio_derivatives" ] || [ "$DERIV_SRC" -nt "$PIN_BUILD/pinocchio_derivatives" ]; then
  if [ -z "${CXX:-}" ]; then
    for c in clang++ clang++-14; do command -v "$c" >/dev/null && { export CXX=$c; break; }; done
  fi
  [ -n "${CXX:-}" ] || { echo "error: no clang++: apt-get install -y clang-14" >&2; exit 1; }
  P="$(ls -d "$PIN_BUILD"/venv/lib/python3*/site-packages/cmeel.prefix | head -1)"
  step "building the computeRNEADerivatives companion with $CXX"
  "$CXX" -O3 -march=native -DNDEBUG -std=c++17 -w -I"$PIN_SRC" \
    -I"$P/include" -I"$P/include/eigen3" -I"$P/include/urdfdom" -I"$P/include/urdfdom_headers" \
    -DBOOST_MPL_LIMIT_LIST_SIZE=30 -DBOOST_MPL_LIMIT_VECTOR_SIZE=30 \
    -DBOOST_MPL_CFG_NO_PREPROCESSED_HEADERS -DBOOST_FUSION_INVOKE_MAX_ARITY=12 \
    -DBENCH_VARIANT=pinocchio_derivatives -DBENCH_CXXFLAGS="-O3 -march=native ($CXX)" \
    "$DERIV_SRC" -o "$PIN_BUILD/pinocchio_derivatives" \
    -L"$P/lib" -Wl,-rpath,"$P/lib" -lurdfdom_model
fi

# --- URDFs -------------------------------------------------------------------
step "exporting URDFs"
cargo build --release --quiet --bin sylva
for m in "${MODELS[@]}"; do
  target/release/sylva export urdf "$m" -o "$OUT/$m.urdf"
done

# --- criterion benches of the generated functions --------------------------------
CRIT_ARGS=(--bench --noplot)
PIN_REPS=11
if [ "$QUICK" = 1 ]; then
  CRIT_ARGS+=(--warm-up-time 0.3 --measurement-time 1)
  PIN_REPS=5
fi
# Builds `benches/generated.rs` (RUSTFLAGS and target folder from the
# environment) and prints the path of its executable.
build_bench() {
  cargo bench --bench generated --no-run --message-format=json 2>/dev/null |
    python3 -c 'import json,sys
for l in sys.stdin:
    try: m=json.loads(l)
    except ValueError: continue
    if m.get("reason")=="compiler-artifact" and m.get("target",{}).get("name")=="generated" and m.get("executable"):
        print(m["executable"])'
}
step "building benches/generated.rs (portable x86-64)"
BIN_PORTABLE="$(build_bench)"
[ -x "$BIN_PORTABLE" ] || { echo "error: could not build benches/generated.rs; run \`cargo bench --bench generated --no-run\`" >&2; exit 1; }
BIN_NATIVE=""
if [ "$NATIVE" = 1 ]; then
  step "building benches/generated.rs with -C target-cpu=native (target/compare-native, first time takes minutes)"
  BIN_NATIVE="$(RUSTFLAGS="-C target-cpu=native" CARGO_TARGET_DIR="$ROOT/target/compare-native" build_bench)"
  [ -x "$BIN_NATIVE" ] || { echo "error: the native build failed" >&2; exit 1; }
fi

# Runs one criterion binary pinned, with its own criterion output folder.
run_crit() { # BIN LABEL
  local dir="$OUT/criterion-$2"
  rm -rf "$dir"
  step "criterion ($2), pinned to CPU $CORE"
  CRITERION_HOME="$dir" taskset -c "$CORE" "$1" "${CRIT_ARGS[@]}" 'generated_' >"$OUT/criterion-$2.log" 2>&1 ||
    { tail -20 "$OUT/criterion-$2.log" >&2; exit 1; }
}
run_pin() { # PASS
  for m in "${MODELS[@]}"; do
    step "Pinocchio $m (pass $1), pinned to CPU $CORE"
    taskset -c "$CORE" "$PIN_BUILD/bench_pinocchio" "$OUT/$m.urdf" --reps "$PIN_REPS" --json >"$OUT/pinocchio-$m-$1.json"
    taskset -c "$CORE" "$PIN_BUILD/pinocchio_derivatives" "$OUT/$m.urdf" --reps "$PIN_REPS" >"$OUT/pinocchio-derivatives-$m-$1.json"
  done
}

# Pinocchio before and after the generated code, so drift shows up.
run_pin 1
run_crit "$BIN_PORTABLE" portable
[ -n "$BIN_NATIVE" ] && run_crit "$BIN_NATIVE" native
run_pin 2
fi

# --- table -------------------------------------------------------------------
python3 - "$OUT" "$NATIVE" "${MODELS[@]}" <<'EOF' | tee "$OUT/table.txt"
import json, os, sys
out, native, models = sys.argv[1], sys.argv[2] == "1", sys.argv[3:]

def crit(label, model, fn, stat):
    # "NAME/k": criterion's generated_<model>_lanes/NAME, k states per call
    per = 1
    group = f"generated_{model}"
    if "/" in fn:
        fn, k = fn.split("/")
        per, group = int(k), f"generated_{model}_lanes"
    v = crit_call(label, group, fn, stat)
    return None if v is None else v / per

def crit_call(label, group, fn, stat):
    d = os.path.join(out, f"criterion-{label}", group, fn, "new")
    try:
        if stat == "median":
            return json.load(open(os.path.join(d, "estimates.json")))["median"]["point_estimate"]
        s = json.load(open(os.path.join(d, "sample.json")))
        return min(t / i for t, i in zip(s["times"], s["iters"]))
    except (OSError, KeyError, ValueError):
        return None

def pin(model, stat):
    # per algorithm: the lower of the two passes' values (favours Pinocchio)
    key = "median_ns" if stat == "median" else "min_ns"
    best, checks = {}, True
    for k in (1, 2):
        for f in (f"pinocchio-{model}-{k}.json", f"pinocchio-derivatives-{model}-{k}.json"):
            j = json.load(open(os.path.join(out, f)))
            checks &= j["checks_ok"]
            for r in j["results"]:
                if f.startswith("pinocchio-derivatives") and r["name"] == "rnea":
                    continue
                v = r.get(key, r["median_ns"])
                best[r["name"]] = min(best.get(r["name"], float("inf")), v)
    return best, checks

# (row, generated function, Pinocchio algorithms: the fastest one counts)
rows = [
    ("tau = M qdd + V + G + F", "inverse_dynamics", ["rnea"]),
    ("M", "mass_matrix", ["crba LOCAL (upper triangle only)"]),
    ("G", "gravity", ["computeGeneralizedGravity"]),
    ("V + G (+ F)", "bias", ["nonLinearEffects"]),
    ("forward dynamics", "forward_dynamics",
     ["aba LOCAL", "aba WORLD", "FD = crba + nle + cholesky"]),
    ("dtau/dq, dtau/dqd", "inverse_dynamics_derivatives", ["computeRNEADerivatives"]),
    # many states: sylva's time per state with 8 per call (SIMD lanes)
    ("FD, 8 states per call", "forward_dynamics_lanes_x8/8",
     ["aba LOCAL", "aba WORLD", "FD = crba + nle + cholesky"]),
]
labels = ["portable"] + (["native"] if native else [])
for stat, title in [
    ("median", "Median ns per call"),
    ("best", "Best ns per call (criterion: fastest sample; Pinocchio: fastest repetition)"),
]:
    print()
    print(f"{title}; pinned to one core, one session; ratio = sylva / Pinocchio")
    print("(speed-up = its inverse). Pinocchio: fastest listed algorithm, lower of two passes.")
    hdr = f"{'model':<7} {'function':<24} {'Pinocchio':>10}"
    for l in labels:
        hdr += f" {'sylva ' + l:>16} {'ratio':>6} {'speed-up':>8}"
    print(hdr)
    print("-" * len(hdr))
    worst = {l: float("inf") for l in labels}
    for m in models:
        p, ok = pin(m, stat)
        for name, fn, algs in rows:
            pv = min(p[a] for a in algs if a in p)
            line = f"{m:<7} {name:<24} {pv:>10.1f}"
            for l in labels:
                s = crit(l, m, fn, stat)
                if s is None:
                    line += f" {'-':>16} {'-':>6} {'-':>8}"
                    continue
                line += f" {s:>16.1f} {s / pv:>6.3f} {pv / s:>7.1f}x"
                if m == "feric8" and fn in ("inverse_dynamics", "mass_matrix", "gravity", "bias", "forward_dynamics"):
                    worst[l] = min(worst[l], pv / s)
            print(line)
        if not ok:
            print(f"warning: Pinocchio's own consistency checks failed on {m}")
    for l in labels:
        print(f"feric8, smallest speed-up of tau, M, G, V + G, FD ({l}, {stat}): {worst[l]:.1f}x")
EOF
echo >&2
echo "results: $OUT (table.txt, pinocchio-*.json, criterion-*/)" >&2
