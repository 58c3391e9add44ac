#!/usr/bin/env bash
# The control figures of docs/results.md on CartPole-v1: the DQN expert, then AggreVaTeD with the
# MLP[1000] (K = 10, seeds 1-4) and every learner with K = 50 (seed 1), each scored by its mean
# test return beside the expert's.
#
#   scripts/control.sh [--out DIR] [--env CartPole-v1] [--iterations 30]
#
# Output: DIR/control.md (a markdown table), DIR/<run>.json (each `train --json` summary) and
# the expert DIR/<env>-dqn.json; default DIR results/control. A few minutes on 2 cores.
set -euo pipefail

cd "$(dirname "$0")/.."
out=results/control
env=CartPole-v1
iterations=30
while [ $# -gt 0 ]; do
    case "$1" in
        --out) out="${2:?--out needs a folder}"; shift ;;
        --env) env="${2:?--env needs a name}"; shift ;;
        --iterations) iterations="${2:?--iterations needs a number}"; shift ;;
        -h|--help) awk 'NR > 1 && !/^#/ { exit } NR > 1 { sub(/^# ?/, ""); print }' "$0"; exit 0 ;;
        *) echo "control.sh: unknown argument $1 (see --help)" >&2; exit 2 ;;
    esac
    shift
done
cargo build --release --quiet
bin="${CARGO_TARGET_DIR:-target}/release/aggrevated"
mkdir -p "$out"
name=$(echo "$env" | tr '[:upper:]' '[:lower:]')
expert="$out/$name-dqn.json"
echo "== expert: $expert"
"$bin" control expert --env "$env" --out "$expert"

# One run: ALGO K SEED (K "-" for the random baseline, which reads none).
run() {
    local algo=$1 k=$2 seed=$3 stem="$out/$1-k$2-s$3" args=()
    [ "$k" = - ] || args=(--episodes "$k")
    "$bin" train --env "$env" --expert "$expert" --algo "$algo" --policy mlp "${args[@]}" \
        --iterations "$iterations" --seed "$seed" --json --out "$stem.model" > "$stem.json.tmp"
    mv "$stem.json.tmp" "$stem.json"
    echo "$algo K=$k seed $seed: done"
}
for seed in 1 2 3 4; do run aggrevated 10 "$seed"; done
for algo in aggrevated dagger sl rl; do run "$algo" 50 1; done
run random - 1

# The table, from the summaries.
python3 - "$out" "$env" "$iterations" "$expert" > "$out/control.md" <<'PY'
import glob, json, os, sys
out, env, iterations, expert = sys.argv[1:]
print(f"# {env}: mean test return of the policy chosen on validation\n")
print(f"MLP[1000], {iterations} iterations; the DQN expert `{expert}`.\n")
print("| algorithm | K | seed | test return | validation return | expert's test return | s |")
print("| --- | --- | --- | --- | --- | --- | --- |")
for f in sorted(glob.glob(os.path.join(out, "*-k*-s*.json"))):
    stem = os.path.basename(f)[:-5]
    k = stem.rsplit("-k", 1)[1].split("-s")[0]
    r = json.load(open(f))
    print(f"| {r['algo']} | {k} | {r['config']['seed']} | {r['return']['test']:.1f} | "
          f"{r['return']['validation']:.1f} | {r['expert_return']['test']:.1f} | {r['seconds']:.1f} |")
PY
cat "$out/control.md"
