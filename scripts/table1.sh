#!/usr/bin/env bash
# Table 1 and Figure 3 of Deeply AggreVaTeD (Sun et al., ICML 2017) on handwritten algebra:
# every row, 3 seeds, on crohme-equations and the shipped synthetic set, then `aggrevated report`.
#
#   scripts/table1.sh [--quick] [--paper-settings] [--labels] [--bilstm]
#                     [--data synthetic|crohme|DIR]... [--out DIR] [--iterations N]
#                     [--mlp-iterations N] [--bilstm-iterations N] [--seeds "1 2 3"] [--jobs N]
#                     [--extra-data DIR] [--rows main] [--ink]
#
# --data (repeatable; default: crohme and synthetic): `synthetic` is the shipped set, `crohme`
# imports crohme-equations from ../shared/data/crohme (skipped with a message when absent), and
# DIR is either a prepared dataset (has dataset.json) or a CROHME folder to import.
# Settings: each row's preset in configs/table1/ (beyond the paper, the default: the settings that
# raised AggreVaTeD seq2seq under writer cross-validation, see the presets' headers) or, with
# --paper-settings, in configs/table1-paper/ (the paper's configuration, 250 iterations, the default
# table until session 20; --labels then labels every parser but the random baseline's). Where a
# pool is lent (crohme-equations: crohme-all, or --extra-data DIR) every row of the default table
# reads the ink + pool recognizer. Iterations: 500 on crohme-equations and 250 on the synthetic
# set, which keeps the whole table inside the hour (--iterations sets both). Each run's whole
# config is written beside it (RUN.toml, `train --print-config`).
# --bilstm (beyond the paper): also AggreVaTeD with the bilstm policy (the seq2seq policy whose
# decoder reads a bidirectional encoder at the items), with posteriors and with gold classes;
# about 20 more minutes on crohme-equations. Under --paper-settings they take, on
# crohme-equations, the settings that raised them under writer cross-validation (row
# bilstm-ink-extra-j03-lr01-500: 0.898 against 0.870, seeds 1-2): geometry jitter 0.3, the
# cosine rate to 0.1, twice the iterations (--bilstm-iterations) and the ink + pool recognizer.
# --rows main: only the rows issue 30 asks for at CROHME scale (AggreVaTeD seq2seq and bilstm,
# each with posteriors and gold classes, AggreVaTeD MLP, DAgger, SL, random): about half the runs.
# --ink: every row's recognizer reads the online pen features (already so where a pool is lent).
# crohme-all at scale: scripts/table1.sh --data results/data/crohme-all-cw --rows main --ink
# (import it with `data import-crohme ../shared/data/crohme --benchmark crohme-all
# --split-by collection-writer`).
# --quick: 1 seed, a few iterations, recognizers fitted for 6 epochs, out results/quick (about
# a minute on a built tree; checks the pipeline only).
# --jobs: training runs at once (default: the number of cores), each with cores/jobs threads;
# results do not depend on it (runs are reproducible whatever their thread count).
# Output: OUT/table1.md, table1.csv, figure3.png, figure3.csv; runs in OUT/runs/<dataset>/ with
# the configs they read, the ensembles of their models (eval --model repeated) in
# OUT/runs/<dataset>/ensembles/, each run's test evaluation per expression (for the report's
# bootstrap) in OUT/runs/<dataset>/evals/.
set -euo pipefail

cd "$(dirname "$0")/.."
quick=0
paper=0
labels=0
bilstm=0
main_rows=0
ink=0
data=()
out=""
iterations=""
mlp_iterations=""
bilstm_iterations=""
extra=""
seeds=""
jobs=""
while [ $# -gt 0 ]; do
    case "$1" in
        --quick) quick=1 ;;
        --paper-settings) paper=1 ;;
        --labels) labels=1 ;;
        --bilstm) bilstm=1 ;;
        --rows) [ "${2:-}" = main ] || { echo "table1.sh: --rows takes 'main'" >&2; exit 2; }; main_rows=1; shift ;;
        --ink) ink=1 ;;
        --tuned) ;; # the default since session 21
        --data) data+=("${2:?--data needs a value}"); shift ;;
        --out) out="${2:?--out needs a folder}"; shift ;;
        --iterations) iterations="${2:?--iterations needs a number}"; shift ;;
        --mlp-iterations) mlp_iterations="${2:?--mlp-iterations needs a number}"; shift ;;
        --bilstm-iterations) bilstm_iterations="${2:?--bilstm-iterations needs a number}"; shift ;;
        --extra-data) extra="${2:?--extra-data needs a folder}"; shift ;;
        --seeds) seeds="${2:?--seeds needs a list}"; shift ;;
        --jobs) jobs="${2:?--jobs needs a number}"; shift ;;
        -h|--help) awk 'NR > 1 && !/^#/ { exit } NR > 1 { sub(/^# ?/, ""); print }' "$0"; exit 0 ;;
        *) echo "table1.sh: unknown argument $1 (see --help)" >&2; exit 2 ;;
    esac
    shift
done
[ ${#data[@]} -gt 0 ] || data=(crohme synthetic)
[ $paper = 1 ] || labels=1
if [ $quick = 1 ]; then
    out="${out:-results/quick}"; iterations="${iterations:-8}"; mlp_iterations="${mlp_iterations:-3}"
    seeds="${seeds:-1}"
else
    out="${out:-results}"; seeds="${seeds:-1 2 3}"
fi
cores=$(nproc 2>/dev/null || echo 2)
jobs="${jobs:-$cores}"
for n in $iterations $mlp_iterations $bilstm_iterations "$jobs"; do
    case "$n" in ''|*[!0-9]*|0) echo "table1.sh: iterations and jobs must be positive numbers, got '$n'" >&2; exit 2 ;; esac
done
threads=$(( cores / jobs > 0 ? cores / jobs : 1 ))
# Measured times per run on 2 cores, 2 runs at once, 500 iterations on crohme-equations with
# this script's settings (results/s20/table-tuned): seq2seq 76 s, its natural gradient 102 s,
# DAgger 312 s, MLP 128 s (natural 353 s), SL 30 s, the paper's HoG inputs 97 s, bilstm 208 s,
# plus about 200 s for each seed's ink + pool recognizer; under --paper-settings (250
# iterations, results/s18/table-malloc) seq2seq 36 s, DAgger 134 s, natural MLP 154 s.

# A dataset's iteration budget: --iterations, else 250 under --paper-settings or on the
# synthetic set, else 500.
budget() {
    if [ -n "$iterations" ]; then echo "$iterations"
    elif [ $paper = 1 ] || [ "$1" = synthetic ]; then echo 250
    else echo 500; fi
}

echo "== building (cargo build --release)"
cargo build --release
bin="${CARGO_TARGET_DIR:-target}/release/aggrevated"
[ -x "$bin" ] || { echo "table1.sh: no binary at $bin after the build" >&2; exit 1; }

runs="$out/runs"
mkdir -p "$runs"
# Each row's settings are a preset: configs/table1/ for the default table, configs/table1-paper/
# under --paper-settings (see their headers). What depends on the dataset is passed on top of it:
# the iteration budget, SL-RL's phase length (4/5 of the budget), the recognizer lent a pool, and
# --quick's short recognizer fits.
presets=configs/table1
[ $paper = 1 ] && presets=configs/table1-paper
# --quick checks the pipeline, not the recognizer: its fits take 6 epochs instead of 60 (the
# crohme-equations bilstm row's lent recognizer took 3.5 of --quick's 4.4 min at 60).
quick_set=()
[ $quick = 1 ] && quick_set=(--set recognizer.epochs=6)

# Resolve each --data value to "name path" (importing CROHME as needed); pools[name] is the
# prepared dataset lent to that dataset's recognizer.
datasets=()
declare -A pools=()
for d in "${data[@]}"; do
    case "$d" in
        synthetic) datasets+=("synthetic synthetic") ;;
        *)
            src="$d"
            [ "$d" = crohme ] && src=../shared/data/crohme
            if [ -f "$src/dataset.json" ]; then
                datasets+=("$(basename "$src") $src")
                [ -n "$extra" ] && pools[$(basename "$src")]="$extra"
            elif [ -f "$src/manifest.tsv" ]; then
                prepared="$out/data/crohme-equations"
                echo "== importing crohme-equations and crohme-all from $src"
                "$bin" data import-crohme "$src" --benchmark crohme-equations --out "$prepared"
                "$bin" data import-crohme "$src" --benchmark crohme-all --out "$out/data/crohme-all"
                datasets+=("crohme-equations $prepared")
                pools[crohme-equations]="${extra:-$out/data/crohme-all}"
            elif [ "$d" = crohme ]; then
                echo "skipped crohme-equations: $src not found (pass --data DIR)"
            else
                echo "table1.sh: $d is neither a prepared dataset (dataset.json) nor a CROHME folder (manifest.tsv)" >&2
                exit 2
            fi
            ;;
    esac
done
[ ${#datasets[@]} -gt 0 ] || { echo "table1.sh: no dataset to run" >&2; exit 1; }

# Table 1's rows (algo policy inputs) with our inputs: the class posteriors of the symbol
# recognizer plus geometry; the ablation's rows with the paper's inputs (HoG of the latest
# items) and AggreVaTeD's with HoG + geometry of the same items (what the geometry adds alone;
# our three items per structure, `--features geometry --appearance hog`, were a row until
# session 17: 0.827 on crohme-equations, results/s17/table), and the perfect-recognition
# diagnostic (gold classes) that bounds what recognition costs. Inputs are spelled as in run
# names: features[+appearance]. The order is the order of the runs (the report sorts the rows
# itself): the random baseline first, since its runs fit each seed's recognizer for the rows
# after them (cached), then the rows that read no recognizer, which keep both cores busy while
# the last seed's recognizer is fitted, then the rest longest first, so that short runs fill the
# end.
rows=(
    "random seq2seq geometry+posterior"
    "aggrevated seq2seq paper" "aggrevated seq2seq paper-geometry"
    "aggrevated-natural mlp geometry+posterior" "dagger seq2seq geometry+posterior"
)
[ $bilstm = 1 ] && rows+=("aggrevated bilstm geometry+posterior" "aggrevated bilstm geometry+gold")
rows+=(
    "aggrevated mlp geometry+posterior" "aggrevated-natural seq2seq geometry+posterior"
    "sl mlp geometry+posterior" "aggrevated seq2seq geometry+posterior"
    "aggrevated seq2seq geometry+gold" "sl seq2seq paper" "sl-rl seq2seq geometry+posterior"
    "sl seq2seq geometry+posterior" "rl seq2seq geometry+posterior"
)
if [ $main_rows = 1 ]; then
    # The same order rule as above: random first, the gold-class rows early, longest first.
    rows=(
        "random seq2seq geometry+posterior" "aggrevated seq2seq geometry+gold"
        "aggrevated bilstm geometry+gold" "dagger seq2seq geometry+posterior"
        "aggrevated bilstm geometry+posterior" "aggrevated mlp geometry+posterior"
        "aggrevated seq2seq geometry+posterior" "sl seq2seq geometry+posterior"
    )
fi
total=$(( ${#datasets[@]} * ${#rows[@]} * $(echo $seeds | wc -w) ))
k=0
running=0

# The preset of a row: ALGO-POLICY, the paper's inputs' twin without the geometry jitter
# (-hog) in the default table, the bilstm's lent-pool settings (-pool) under --paper-settings.
preset_of() {
    local algo=$1 policy=$2 features=$3 name=$4 p="$1-$2"
    if [ $paper = 0 ] && [ "$features" = paper ] && [ -f "$presets/$p-hog.toml" ]; then p="$p-hog"; fi
    if [ $paper = 1 ] && [ "$policy" = bilstm ] && [ -n "${pools[$name]:-}" ]; then p="$p-pool"; fi
    [ -f "$presets/$p.toml" ] || { echo "table1.sh: no preset $presets/$p.toml" >&2; return 1; }
    echo "$presets/$p.toml"
}

# One training run (in the background); its summary appears only once it is complete. The run's
# whole config (preset and overrides) is written beside it as RUN.toml.
train_one() {
    local k=$1 name=$2 path=$3 dir=$4 algo=$5 policy=$6 inputs=$7 features=$8 appearance=$9
    local seed=${10} n=${11} n_ds=${12}
    local run="$dir/$algo-$policy-$inputs-s$seed" t0=$SECONDS
    local cfg cache="$dir/recognizers/s$seed.json"
    cfg=$(preset_of "$algo" "$policy" "$features" "$name") || return 1
    local sets=("${quick_set[@]}")
    [ "$algo" = sl-rl ] && sets+=(--set "algo.sl_iterations=$((n_ds * 4 / 5))")
    [ $labels = 1 ] && [ $paper = 1 ] && [ "$algo" != random ] && sets+=(--set parsing.features.labels=true)
    [ $ink = 1 ] && sets+=(--set recognizer.ink=true)
    if [ -n "${pools[$name]:-}" ]; then
        if [ $paper = 0 ]; then
            # Every row of the dataset reads the lent recognizer: pen features, the pool's symbols.
            sets+=(--set recognizer.ink=true --set "recognizer.extra_data=\"${pools[$name]}\"")
            cache="$dir/recognizers/lent-s$seed.json"
        elif [ "$policy" = bilstm ]; then
            sets+=(--set "recognizer.extra_data=\"${pools[$name]}\"")
            cache="$dir/recognizers/bilstm-s$seed.json"
        fi
    fi
    local args=(--data "$path" --config "$cfg" "${sets[@]}" --features "$features"
        --appearance "$appearance" --seed "$seed" --threads "$threads" --iterations "$n")
    "$bin" train "${args[@]}" --print-config > "$run.toml"
    if ! "$bin" train "${args[@]}" --recognizer-cache "$cache" --json \
        --out "$run.model" > "$run.json.tmp"; then
        echo "table1.sh: training failed: $run (log $run.csv)" >&2
        return 1
    fi
    mv "$run.json.tmp" "$run.json"
    echo "[$k/$total] $name $algo $policy $inputs seed $seed, $n iterations: $((SECONDS - t0)) s"
}

# Waits for one run to finish; on a failure stops the others and exits.
reap() {
    if ! wait -n; then
        echo "table1.sh: stopping: a training run failed" >&2
        kill $(jobs -p) 2>/dev/null || true
        exit 1
    fi
    running=$((running - 1))
}
for ds in "${datasets[@]}"; do
    name="${ds%% *}"; path="${ds#* }"
    dir="$runs/$name"
    mkdir -p "$dir"
    # Only this script's own outputs: an earlier run must not leak into the table.
    find "$dir" -maxdepth 1 -type f \( -name '*.csv' -o -name '*.json' -o -name '*.model' \
        -o -name '*.ckpt' -o -name '*.toml' \) -delete
    rm -rf "$dir/recognizers" "$dir/ensembles" "$dir/evals"
    mkdir -p "$dir/recognizers"
    n_ds=$(budget "$name")
    n_mlp="${mlp_iterations:-$n_ds}"
    n_bilstm="${bilstm_iterations:-$n_ds}"
    if [ -n "${pools[$name]:-}" ]; then
        [ -f "${pools[$name]}/dataset.json" ] || { echo "table1.sh: ${pools[$name]} is not a prepared dataset" >&2; exit 2; }
        [ $paper = 1 ] && n_bilstm="${bilstm_iterations:-$((n_ds * 2))}"
    fi
    for row in "${rows[@]}"; do
        read -r algo policy inputs <<< "$row"
        features="${inputs%%+*}"
        appearance=hog
        [ "$inputs" != "$features" ] && appearance="${inputs#*+}"
        n="$n_ds"
        [ "$policy" = mlp ] && n="$n_mlp"
        [ "$policy" = bilstm ] && n="$n_bilstm"
        for seed in $seeds; do
            k=$((k + 1))
            [ $running -lt "$jobs" ] || reap
            train_one "$k" "$name" "$path" "$dir" "$algo" "$policy" "$inputs" "$features" \
                "$appearance" "$seed" "$n" "$n_ds" &
            running=$((running + 1))
        done
    done
done
while [ $running -gt 0 ]; do reap; done

# Each run's chosen policy on test, per expression: the report resamples the test expressions
# to show how much of each row the split's draw decides.
echo "== test evaluations per expression"
for ds in "${datasets[@]}"; do
    name="${ds%% *}"; path="${ds#* }"
    dir="$runs/$name"
    rm -rf "$dir/evals"
    mkdir -p "$dir/evals"
    for model in "$dir"/*.model; do
        run="$(basename "$model" .model)"
        "$bin" eval --data "$path" --split test --threads "$cores" --json --model "$model" \
            > "$dir/evals/$run.test.json.tmp"
        mv "$dir/evals/$run.test.json.tmp" "$dir/evals/$run.test.json"
    done
done

# Ensembles (beyond the paper): the trained models deciding together (`eval --model` repeated),
# each "name: run-prefix..." over every seed; the report sets them against their members.
ensembles=(
    "aggrevated-seq2seq: aggrevated-seq2seq-geometry+posterior"
    "aggrevated-bilstm: aggrevated-bilstm-geometry+posterior"
    "aggrevated-all: aggrevated-seq2seq-geometry+posterior aggrevated-natural-seq2seq-geometry+posterior aggrevated-mlp-geometry+posterior aggrevated-natural-mlp-geometry+posterior"
)
echo "== ensembles"
for ds in "${datasets[@]}"; do
    name="${ds%% *}"; path="${ds#* }"
    dir="$runs/$name"
    mkdir -p "$dir/ensembles"
    for e in "${ensembles[@]}"; do
        label="${e%%:*}"
        models=()
        for prefix in ${e#*:}; do
            for seed in $seeds; do
                if [ -f "$dir/$prefix-s$seed.model" ]; then models+=(--model "$dir/$prefix-s$seed.model"); fi
            done
        done
        # Without --bilstm there are no bilstm models to ensemble.
        [ ${#models[@]} -gt 0 ] || continue
        for split in validation test; do
            "$bin" eval --data "$path" --split "$split" --threads "$cores" --json "${models[@]}" \
                > "$dir/ensembles/$label.$split.json.tmp"
            mv "$dir/ensembles/$label.$split.json.tmp" "$dir/ensembles/$label.$split.json"
        done
        echo "$name ensemble $label: $(( ${#models[@]} / 2 )) models"
    done
done

echo "== report"
"$bin" report --runs "$runs" --out "$out" --wall-seconds "$SECONDS"
echo "table1.sh: done in $SECONDS s; see $out/table1.md and $out/figure3.png"
