#!/usr/bin/env bash
# Environment speed side by side with the Python references: `aggrevated bench envs` and
# scripts/bench_gymnasium.py (gymnasium's CartPole-v1 and Acrobot-v1, MuJoCo's Hopper-v4 and
# Walker2d-v4) under the same protocol (uniformly random actions, resets included, the median
# of repeats), alternating ours and theirs for R rounds in one run on the same machine.
#
#   scripts/bench_envs.sh [--json] [--steps 20000] [--repeats 3] [--rounds 3] [--out DIR] [--python PY]
#
# - PY (default target/gym-venv/bin/python, a virtual environment this script creates with
#   `pip install "gymnasium[mujoco]"` when it is missing).
# - Each figure is the median over the rounds of each run's median of N repeats; each ratio is
#   ours / theirs in steps per second (above 1: we are faster), with its range over the rounds.
# - Prints a table, or with --json one object {"CartPole-v1", "Acrobot-v1", "Hopper",
#   "Walker"}, each ours / theirs, and "detail" with every rate. Writes the object to
#   DIR/envs.json (default DIR: results/bench-envs).
set -euo pipefail

cd "$(dirname "$0")/.."
json=0
steps=20000
repeats=3
rounds=3
out=results/bench-envs
py=""
while [ $# -gt 0 ]; do
    case "$1" in
        --json) json=1 ;;
        --steps) steps="${2:?--steps needs a count}"; shift ;;
        --repeats) repeats="${2:?--repeats needs a count}"; shift ;;
        --rounds) rounds="${2:?--rounds needs a count}"; shift ;;
        --out) out="${2:?--out needs a folder}"; shift ;;
        --python) py="${2:?--python needs an interpreter}"; shift ;;
        -h|--help) awk 'NR > 1 && !/^#/ { exit } NR > 1 { sub(/^# ?/, ""); print }' "$0"; exit 0 ;;
        *) echo "bench_envs.sh: unknown option $1 (see --help)" >&2; exit 2 ;;
    esac
    shift
done

if [ -z "$py" ]; then
    py=target/gym-venv/bin/python
    if ! [ -x "$py" ] || ! "$py" -c 'import gymnasium, mujoco' 2>/dev/null; then
        echo "bench_envs.sh: installing gymnasium and MuJoCo into target/gym-venv" >&2
        python3 -m venv target/gym-venv
        target/gym-venv/bin/pip install --quiet "gymnasium[mujoco]" >&2
    fi
fi
"$py" -c 'import gymnasium, mujoco' || { echo "bench_envs.sh: $py cannot import gymnasium and mujoco" >&2; exit 1; }

cargo build --release --quiet
bin="${CARGO_TARGET_DIR:-target}/release/aggrevated"
mkdir -p "$out"
rm -f "$out"/ours-*.json "$out"/theirs-*.json
for r in $(seq 1 "$rounds"); do
    "$bin" bench envs --steps "$steps" --repeats "$repeats" --json > "$out/ours-$r.json"
    "$py" scripts/bench_gymnasium.py --steps "$steps" --repeats "$repeats" > "$out/theirs-$r.json"
done
versions=$("$py" -c 'import gymnasium, mujoco; print(gymnasium.__version__, mujoco.__version__)')

python3 - "$out" "$rounds" "$json" "$versions" <<'EOF'
import json, statistics, sys
out, rounds, as_json, versions = sys.argv[1], int(sys.argv[2]), sys.argv[3] == "1", sys.argv[4]
ours = [json.load(open(f"{out}/ours-{r}.json")) for r in range(1, rounds + 1)]
theirs = [json.load(open(f"{out}/theirs-{r}.json")) for r in range(1, rounds + 1)]
result, detail = {}, {"gymnasium_mujoco": versions, "rounds": rounds}
for env in ["CartPole-v1", "Acrobot-v1", "Hopper", "Walker"]:
    o = [x[env] for x in ours]
    t = [x[env] for x in theirs]
    per_round = [a / b for a, b in zip(o, t)]
    result[env] = statistics.median(o) / statistics.median(t)
    detail[env] = {"ours": o, "theirs": t, "ratio_range": [min(per_round), max(per_round)]}
result["detail"] = detail
json.dump(result, open(f"{out}/envs.json", "w"), indent=1)
if as_json:
    print(json.dumps(result))
else:
    print(f"steps per second, median of {rounds} rounds (gymnasium, mujoco {versions})")
    print(f"{'env':<12} {'ours':>12} {'theirs':>10} {'ours/theirs':>12}  range")
    for env in ["CartPole-v1", "Acrobot-v1", "Hopper", "Walker"]:
        d = detail[env]
        lo, hi = d["ratio_range"]
        print(f"{env:<12} {statistics.median(d['ours']):>12.0f} {statistics.median(d['theirs']):>10.0f} "
              f"{result[env]:>12.2f}  {lo:.2f}-{hi:.2f}")
EOF
