#!/usr/bin/env bash
# Policy improvement from a weak expert (issue 32): each learner trained with a given expert
# file as its expert (a DQN, or a model an earlier `train --env` wrote: its greedy policy, Q by
# roll-outs), 3 seeds; does the learner's kept policy beat the expert it imitated?
#
#   scripts/improve.sh [--out DIR] [--iterations 20] [--episodes 20] [--seeds "1 2 3"]
#                      [--algos "aggrevated dagger"] ENV=EXPERT [ENV=EXPERT ...]
#
# - Each learner reads the environment's preset configs/control/<name>.toml for its top-level
#   keys and [policy] (as scripts/figure2.sh does), and its own [algo] defaults but K; the
#   preset's own learner keeps its [algo] section.
# - Output: DIR/<env>/<expert stem>/<algo>/seed<N>/ (run.json, run.csv, config.toml, run.model)
#   and DIR/improve.md: per (environment, expert, learner) the expert's test return, the
#   initial policy's (iteration 0 of the log), the kept policy's (mean +- std over seeds), and
#   how many seeds beat the expert. Default DIR results/improve.
set -euo pipefail

cd "$(dirname "$0")/.."
out=results/improve
iterations=20
episodes=20
seeds="1 2 3"
algos="aggrevated dagger"
pairs=()
while [ $# -gt 0 ]; do
    case "$1" in
        --out) out="${2:?--out needs a folder}"; shift ;;
        --iterations) iterations="${2:?--iterations needs a number}"; shift ;;
        --episodes) episodes="${2:?--episodes needs a number}"; shift ;;
        --seeds) seeds="${2:?--seeds needs numbers}"; shift ;;
        --algos) algos="${2:?--algos needs names}"; shift ;;
        -h|--help) awk 'NR > 1 && !/^#/ { exit } NR > 1 { sub(/^# ?/, ""); print }' "$0"; exit 0 ;;
        *=*) pairs+=("$1") ;;
        *) echo "improve.sh: unknown argument $1 (see --help)" >&2; exit 2 ;;
    esac
    shift
done
[ ${#pairs[@]} -gt 0 ] || { echo "improve.sh: give at least one ENV=EXPERT" >&2; exit 2; }
cargo build --release --quiet
bin="${CARGO_TARGET_DIR:-target}/release/aggrevated"
mkdir -p "$out"

preset_of() { echo "configs/control/$(echo "$1" | tr '[:upper:]' '[:lower:]' | sed 's/-v[0-9]*$//').toml"; }

# write_config ENV ALGO FILE: the preset, or its top-level keys and [policy] with ALGO's defaults.
write_config() {
    local preset named
    preset=$(preset_of "$1")
    [ -f "$preset" ] || { echo "improve.sh: no preset $preset for $1" >&2; exit 1; }
    named=$(awk '/^\[/ { s = $0 } s == "[algo]" && /^name *=/ { gsub(/^name *= *"|".*$/, ""); print; exit }' "$preset")
    if [ "$named" = "$2" ]; then cp "$preset" "$3"; return; fi
    { awk '/^\[algo/ { exit } { print }' "$preset"; printf '[algo]\nname = "%s"\n' "$2"; } > "$3"
}

for pair in "${pairs[@]}"; do
    env=${pair%%=*}
    expert=${pair#*=}
    [ -f "$expert" ] || { echo "improve.sh: no expert file $expert" >&2; exit 1; }
    stem=$(basename "$(dirname "$expert")")-$(basename "${expert%.*}")
    for algo in $algos; do
        for seed in $seeds; do
            dir="$out/$env/$stem/$algo/seed$seed"
            mkdir -p "$dir"
            write_config "$env" "$algo" "$dir/config.toml"
            "$bin" train --env "$env" --expert "$expert" --config "$dir/config.toml" \
                --iterations "$iterations" --episodes "$episodes" --seed "$seed" \
                --json --out "$dir/run.model" > "$dir/run.json.tmp"
            mv "$dir/run.json.tmp" "$dir/run.json"
            printf '{"expert":"%s"}\n' "$expert" > "$dir/expert.json"
            echo "$env $stem $algo seed $seed: done"
        done
    done
done

python3 - "$out" > "$out/improve.md" <<'PY'
import csv, glob, json, os, statistics, sys
out = sys.argv[1]
rows = {}
for f in sorted(glob.glob(os.path.join(out, "*", "*", "*", "seed*", "run.json"))):
    d = os.path.dirname(f)
    env, stem, algo = d.split(os.sep)[-4:-1]
    r = json.load(open(f))
    with open(os.path.join(d, "run.csv")) as c:
        first = next(csv.DictReader(c))
    key = (env, stem, algo)
    rows.setdefault(key, []).append((r["expert_return"]["test"], float(first["test"]), r["return"]["test"], r["best_iteration"]))
print("# Policy improvement from a given expert\n")
print("Mean greedy test return (100 fixed starts) of the kept policy (chosen on validation), "
      "beside its expert's and the initial policy's (iteration 0), over seeds.\n")
print("| environment | expert | learner | seeds | expert test | initial test | kept test | seeds above expert | best iterations |")
print("|---|---|---|---|---|---|---|---|---|")
for (env, stem, algo), v in sorted(rows.items()):
    e = v[0][0]
    init = statistics.mean(x[1] for x in v)
    kept = [x[2] for x in v]
    sd = statistics.stdev(kept) if len(kept) > 1 else 0.0
    above = sum(k > e for k in kept)
    its = ", ".join(str(x[3]) for x in v)
    print(f"| {env} | {stem} | {algo} | {len(v)} | {e:.1f} | {init:.1f} | {statistics.mean(kept):.1f} ± {sd:.1f} | {above} of {len(v)} | {its} |")
PY
cat "$out/improve.md"
