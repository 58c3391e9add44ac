#!/usr/bin/env bash
# Figure 2 of the paper (Sun et al. 2017): on CartPole-v1, Acrobot-v1, Acrobot-POMDP, Hopper and
# Walker, the return of AggreVaTeD (regular and natural), REINFORCE and TNPG against the number of
# episodes, beside the expert's, over the paper's trials; then `aggrevated report figure2`.
#
#   scripts/figure2.sh [--quick] [--out DIR] [--envs "CartPole-v1 Acrobot-v1 ..."]
#                      [--iterations N] [--seeds "1 2 3"] [--algos "aggrevated dagger ..."]
#                      [--set KEY=VALUE ...]
#
# - Experts: models/experts/<env>-dqn.json for the discrete tasks (trained by `control expert`
#   when missing), models/experts/<robot>-trpo.json for Hopper and Walker (required: the script
#   stops naming the missing file; under --quick it skips that environment instead).
# - Settings: each environment's preset configs/control/<name>.toml (cartpole, acrobot,
#   acrobot-pomdp, hopper, walker) for the algorithm it names; the other learners take its
#   top-level keys and [policy], and their own [algo]: the other AggreVaTeD its shared AggreVaTeD
#   keys, REINFORCE the linear baseline, TNPG its defaults. Without a preset: the paper's policy
#   (16 ReLU units discrete, 64 continuous), no entropy bonus, learner roll-in. The policy is
#   always the config's [policy] (no --policy flag). K = 50, H the environment's default (train
#   --env), 10 seeds on the discrete tasks and 5 on the continuous, the preset's iterations.
# - --quick: 2 seeds, K = 10, 8 iterations on the discrete tasks, and on Hopper and Walker 2
#   iterations (one of behaviour cloning) at H = 25; output in results/figure2-quick. Checks the
#   pipeline, not the numbers.
# - --iterations N and --seeds "..." override the iterations and seeds of every environment;
#   --algos "..." the learners (default the figure's four; any of `train --algo`'s names, e.g.
#   the policy-improvement family "aggrevated dagger aggrevate sl cpi", each with its own
#   defaults beside the preset's top-level keys and [policy]); --set KEY=VALUE (repeatable)
#   passes `train --set` to every run, e.g. --set 'algo.advantage="expert"' with --algos cpi.
#
# Output (default DIR results/figure2): DIR/<env>/<algo>/seed<N>/ with run.csv (the log),
# run.json (the `train --json` line), config.toml (the config the run read), run.model and
# run.ckpt; DIR/<env>/expert.json; and DIR/figure2.png, figure2.csv, figure2.md. A rerun clears an
# environment's earlier runs first. Prints the wall time at the end.
set -euo pipefail

cd "$(dirname "$0")/.."
start=$(date +%s)
quick=0
out=""
envs="CartPole-v1 Acrobot-v1 Acrobot-POMDP Hopper Walker"
iterations=""
seeds=""
algos="aggrevated aggrevated-natural rl tnpg"
sets=()
while [ $# -gt 0 ]; do
    case "$1" in
        --quick) quick=1 ;;
        --out) out="${2:?--out needs a folder}"; shift ;;
        --envs) envs="${2:?--envs needs names}"; shift ;;
        --iterations) iterations="${2:?--iterations needs a number}"; shift ;;
        --seeds) seeds="${2:?--seeds needs numbers}"; shift ;;
        --algos) algos="${2:?--algos needs names}"; shift ;;
        --set) sets+=(--set "${2:?--set needs KEY=VALUE}"); shift ;;
        -h|--help) awk 'NR > 1 && !/^#/ { exit } NR > 1 { sub(/^# ?/, ""); print }' "$0"; exit 0 ;;
        *) echo "figure2.sh: unknown argument $1 (see --help)" >&2; exit 2 ;;
    esac
    shift
done
if [ -z "$out" ]; then
    if [ "$quick" = 1 ]; then out=results/figure2-quick; else out=results/figure2; fi
fi
for env in $envs; do
    case "$env" in
        CartPole-v1|Acrobot-v1|Acrobot-POMDP|Hopper|Walker) ;;
        *) echo "figure2.sh: unknown environment $env (CartPole-v1, Acrobot-v1, Acrobot-POMDP, Hopper, Walker)" >&2; exit 2 ;;
    esac
done

cargo build --release --quiet
bin="${CARGO_TARGET_DIR:-target}/release/aggrevated"
k=50
[ "$quick" = 1 ] && k=10

lower() { echo "$1" | tr '[:upper:]' '[:lower:]'; }
continuous() { [ "$1" = Hopper ] || [ "$1" = Walker ]; }
expert_of() {
    if continuous "$1"; then echo "models/experts/$(lower "$1")-trpo.json"; else echo "models/experts/$(lower "$1")-dqn.json"; fi
}
preset_of() { echo "configs/control/$(lower "$1" | sed 's/-v[0-9]*$//').toml"; }

# The experts: the continuous ones must exist (checked before anything runs), the DQNs are
# trained where missing.
selected=()
for env in $envs; do
    f=$(expert_of "$env")
    if continuous "$env" && [ ! -f "$f" ]; then
        if [ "$quick" = 1 ]; then
            echo "== $env: skipped: its TRPO expert $f is missing (aggrevated control expert --env $env --out $f; see models/experts/README.md)"
            continue
        fi
        echo "figure2.sh: the TRPO expert of $env, $f, is missing (aggrevated control expert --env $env --out $f, a few minutes; see models/experts/README.md)" >&2
        exit 1
    fi
    selected+=("$env")
done
if [ ${#selected[@]} -eq 0 ]; then
    echo "figure2.sh: no environment to run" >&2
    exit 1
fi
for env in "${selected[@]}"; do
    f=$(expert_of "$env")
    if [ ! -f "$f" ]; then
        echo "== $env: no expert at $f: training the DQN expert"
        mkdir -p "$(dirname "$f")"
        "$bin" control expert --env "$env" --out "$f" > /dev/null
    fi
done

# The [algo] section of the learner ALGO, without a preset: the paper's settings.
paper_algo() {
    local env=$1 algo=$2
    printf '[algo]\nname = "%s"\nepisodes = %s\n' "$algo" "$k"
    case "$algo" in
        aggrevated|aggrevated-natural)
            printf 'entropy = 0.0\n\n[algo.alpha]\ninitial = 0.0\ndecay = 0.8\n'
            if continuous "$env"; then printf '\n[algo.continuous]\nclone_iterations = 3\n'; fi ;;
        rl) printf 'baseline = "linear"\n' ;;
    esac
}

# write_config ENV ALGO FILE: the config of one run (see the header).
write_config() {
    local env=$1 algo=$2 file=$3 preset named
    preset=$(preset_of "$env")
    if [ ! -f "$preset" ]; then
        local its=100 hidden=16
        if continuous "$env"; then its=20; hidden=64; fi
        {
            printf '# scripts/figure2.sh: %s on %s, the paper'"'"'s settings (no %s)\n' "$algo" "$env" "$preset"
            printf 'iterations = %s\n\n[policy]\nkind = "mlp"\nhidden = [%s]\n\n' "$its" "$hidden"
            paper_algo "$env" "$algo"
        } > "$file"
        return
    fi
    named=$(awk '/^\[/ { s = $0 } s == "[algo]" && /^name *=/ { gsub(/^name *= *"|".*$/, ""); print; exit }' "$preset")
    if [ "$named" = "$algo" ]; then
        cp "$preset" "$file"
        return
    fi
    {
        printf '# scripts/figure2.sh: %s on %s, from %s (which names %s)\n' "$algo" "$env" "$preset" "${named:-no algorithm}"
        awk '/^\[algo/ { exit } { print }' "$preset"
        case "$algo:$named" in
            aggrevated:aggrevated-natural|aggrevated-natural:aggrevated)
                # The other AggreVaTeD: the keys both read (episodes, entropy, steps, alpha,
                # continuous), not the optimiser of the one the preset names.
                awk -v target="$algo" '
                    /^\[/ { s = $0; gsub(/[[:space:]]/, "", s) }
                    s !~ /^\[algo/ { next }
                    target == "aggrevated-natural" && s ~ /^\[algo\.adam\]/ { next }
                    target == "aggrevated" && s ~ /^\[algo\.natural/ { next }
                    s == "[algo]" && /^name *=/ { print "name = \"" target "\""; next }
                    target == "aggrevated-natural" && s == "[algo]" && /^(lr_final|weight_decay|input_dropout) *=/ { next }
                    { print }' "$preset" ;;
            *) paper_algo "$env" "$algo" ;;
        esac
    } > "$file"
}

# The number at "KEY":{"test":X in a train --json line.
test_of() { sed -n "s/.*\"$1\":{\"test\":\([^,}]*\).*/\1/p" "$2"; }
# The same to one decimal, for the progress lines.
short() { awk -v x="$(test_of "$1" "$2")" 'BEGIN { if (x == "") print "?"; else printf "%.1f", x }'; }

for env in "${selected[@]}"; do
    expert=$(expert_of "$env")
    env_seeds=$seeds
    its=$iterations
    args=()
    if continuous "$env"; then
        [ -n "$env_seeds" ] || env_seeds="1 2 3 4 5"
        if [ "$quick" = 1 ]; then
            env_seeds=${seeds:-"1 2"}
            its=${iterations:-2}
            args+=(--horizon 25)
        fi
    else
        [ -n "$env_seeds" ] || env_seeds="1 2 3 4 5 6 7 8 9 10"
        if [ "$quick" = 1 ]; then
            env_seeds=${seeds:-"1 2"}
            its=${iterations:-8}
        fi
    fi
    [ -z "$its" ] || args+=(--iterations "$its")
    args+=(${sets[@]+"${sets[@]}"})
    rm -rf "${out:?}/$env"
    mkdir -p "$out/$env"
    echo "== $env: expert $expert, K = $k, seeds $env_seeds${its:+, $its iterations}"
    for algo in $algos; do
        for seed in $env_seeds; do
            dir="$out/$env/$algo/seed$seed"
            mkdir -p "$dir"
            write_config "$env" "$algo" "$dir/config.toml"
            extra=()
            if [ "$quick" = 1 ] && continuous "$env"; then
                case "$algo" in aggrevated|aggrevated-natural) extra=(--set algo.continuous.clone_iterations=1) ;; esac
            fi
            t0=$(date +%s)
            "$bin" train --env "$env" --expert "$expert" --algo "$algo" \
                --config "$dir/config.toml" --episodes "$k" --seed "$seed" ${args[@]+"${args[@]}"} ${extra[@]+"${extra[@]}"} \
                --json --out "$dir/run.model" > "$dir/run.json.tmp"
            mv "$dir/run.json.tmp" "$dir/run.json"
            if [ ! -f "$out/$env/expert.json" ]; then
                r=$(test_of expert_return "$dir/run.json")
                [ -z "$r" ] || printf '{"env":"%s","expert_return_test":%s}\n' "$env" "$r" > "$out/$env/expert.json"
            fi
            echo "$env $algo seed $seed: test return $(short return "$dir/run.json") (expert $(short expert_return "$dir/run.json")), $(( $(date +%s) - t0 )) s"
        done
    done
done

wall=$(( $(date +%s) - start ))
"$bin" report figure2 --runs "$out" --out "$out" --wall-seconds "$wall"
cat "$out/figure2.md"
echo "figure2.sh: wall time $wall s ($(awk -v s="$wall" 'BEGIN { printf "%.1f", s / 60 }') min)"
