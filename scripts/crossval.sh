#!/usr/bin/env bash
# Cross-validation by writer of AggreVaTeD parsers on crohme-equations (`aggrevated cv`): each
# row of the comparison trains one parser per writer fold, on the same folds, per seed; then
# `aggrevated cv compare` sets the rows against the first (by default seq2seq: the table's
# seq2seq configuration with untempered posteriors, as measured before "auto" was the default;
# seq2seq-auto is the table's configuration now).
#
#   scripts/crossval.sh [--data DIR] [--extra-data DIR] [--out DIR] [--seeds "1 2"] [--folds 10]
#                       [--rows "a b ..."] [--iterations 250]
#
# --data: a prepared crohme-equations (default: imported from ../shared/data/crohme into
# OUT/data). --extra-data: the prepared pool the *-extra rows lend the recognizer (default:
# crohme-all imported into OUT/data). Rows (default: all): seq2seq, bilstm, seq2seq-gold,
# bilstm-gold, seq2seq-tree, seq2seq-ink, seq2seq-lr01, seq2seq-ink-extra, bilstm-ink-extra,
# seq2seq-ink-extra-t4 (posteriors at temperature 4; shares the ink-extra recognizers),
# seq2seq-t2 (the default recognizer's posteriors at temperature 2), seq2seq-auto,
# bilstm-auto, seq2seq-ink-extra-auto, bilstm-ink-extra-auto (temperature "auto": each fold's
# recognizer picks T by its out-of-fold NLL), seq2seq-auto-lr01, bilstm-auto-lr01 ("auto" and
# the cosine learning rate to 0.1), seq2seq-auto-jitter03 ("auto" and geometry_jitter = 0.3),
# seq2seq-auto-labels ("auto", and the labelled parser of config [parsing.features] labels = true),
# seq2seq-j03-lr01-500 and bilstm-j03-lr01-500 (geometry_jitter = 0.3, lr_final = 0.1 and 500
# iterations whatever --iterations says), seq2seq-ink-extra-j03-lr01-500 and
# bilstm-ink-extra-j03-lr01-500 (the same with the ink-extra-auto recognizer),
# seq2seq-ink-extra-j03-lr01-500-labels (and the labelled parser),
# seq2seq-ink-extra-j03-lr01-500-labels-rs03 and -rs06 (and appearance_resample = 0.3 or 0.6).
# Each row and seed takes about 3-4.5 min (seq2seq; 6-12 min before the LSTM passes skipped
# their padded steps) or 11 min (bilstm) on 2 cores, about twice that for the 500-iteration
# rows, plus about 17 min for the recognizers of an *-extra row (bilstm-ink-extra-j03-lr01-500:
# 37 min with them, 20 min once they are cached); finished folds are reused when run again.
# Output: OUT/<row>-s<seed>/cv.json (and each fold's model, log and result), OUT/crossval.md.
set -euo pipefail

cd "$(dirname "$0")/.."
data=""
extra=""
out="results/crossval"
seeds="1 2"
folds=10
iterations=250
rows="seq2seq bilstm seq2seq-gold bilstm-gold seq2seq-tree seq2seq-ink seq2seq-lr01 seq2seq-ink-extra bilstm-ink-extra seq2seq-ink-extra-t4 seq2seq-t2 seq2seq-auto bilstm-auto seq2seq-ink-extra-auto bilstm-ink-extra-auto seq2seq-auto-lr01 bilstm-auto-lr01 seq2seq-auto-jitter03 seq2seq-auto-labels seq2seq-j03-lr01-500 bilstm-j03-lr01-500 seq2seq-ink-extra-j03-lr01-500 seq2seq-ink-extra-j03-lr01-500-labels seq2seq-ink-extra-j03-lr01-500-labels-rs03 seq2seq-ink-extra-j03-lr01-500-labels-rs06 bilstm-ink-extra-j03-lr01-500"
while [ $# -gt 0 ]; do
    case "$1" in
        --data) data="${2:?--data needs a folder}"; shift ;;
        --extra-data) extra="${2:?--extra-data needs a folder}"; shift ;;
        --out) out="${2:?--out needs a folder}"; shift ;;
        --seeds) seeds="${2:?--seeds needs a list}"; shift ;;
        --folds) folds="${2:?--folds needs a number}"; shift ;;
        --rows) rows="${2:?--rows needs a list}"; shift ;;
        --iterations) iterations="${2:?--iterations needs a number}"; shift ;;
        -h|--help) awk 'NR > 1 && !/^#/ { exit } NR > 1 { sub(/^# ?/, ""); print }' "$0"; exit 0 ;;
        *) echo "crossval.sh: unknown argument $1 (see --help)" >&2; exit 2 ;;
    esac
    shift
done

# The table's configuration for the recurrent policies (untempered), and the variants of it.
base="$out/config.toml"

# row -> policy features appearance config
spec() {
    case "$1" in
        seq2seq) echo "seq2seq geometry posterior $base" ;;
        bilstm) echo "bilstm geometry posterior $base" ;;
        seq2seq-gold) echo "seq2seq geometry gold $base" ;;
        bilstm-gold) echo "bilstm geometry gold $base" ;;
        seq2seq-tree) echo "seq2seq tree posterior $base" ;;
        seq2seq-ink) echo "seq2seq geometry posterior $out/config-ink.toml" ;;
        seq2seq-lr01) echo "seq2seq geometry posterior $out/config-lr01.toml" ;;
        seq2seq-ink-extra) echo "seq2seq geometry posterior $out/config-ink-extra.toml" ;;
        bilstm-ink-extra) echo "bilstm geometry posterior $out/config-ink-extra.toml" ;;
        seq2seq-t2) echo "seq2seq geometry posterior $out/config-t2.toml" ;;
        seq2seq-ink-extra-t4) echo "seq2seq geometry posterior $out/config-ink-extra-t4.toml" ;;
        seq2seq-auto) echo "seq2seq geometry posterior $out/config-auto.toml" ;;
        seq2seq-auto-lr01) echo "seq2seq geometry posterior $out/config-auto-lr01.toml" ;;
        bilstm-auto-lr01) echo "bilstm geometry posterior $out/config-auto-lr01.toml" ;;
        bilstm-auto) echo "bilstm geometry posterior $out/config-auto.toml" ;;
        seq2seq-auto-jitter03) echo "seq2seq geometry posterior $out/config-auto-jitter03.toml" ;;
        seq2seq-auto-labels) echo "seq2seq geometry posterior $out/config-auto-labels.toml" ;;
        seq2seq-j03-lr01-500) echo "seq2seq geometry posterior $out/config-auto-jitter03-lr01.toml 500" ;;
        bilstm-j03-lr01-500) echo "bilstm geometry posterior $out/config-auto-jitter03-lr01.toml 500" ;;
        seq2seq-ink-extra-j03-lr01-500) echo "seq2seq geometry posterior $out/config-ink-extra-auto-jitter03-lr01.toml 500" ;;
        seq2seq-ink-extra-j03-lr01-500-labels) echo "seq2seq geometry posterior $out/config-ink-extra-auto-jitter03-lr01-labels.toml 500" ;;
        seq2seq-ink-extra-j03-lr01-500-labels-rs0[36]) echo "seq2seq geometry posterior $out/config-ink-extra-auto-jitter03-lr01-labels-${1##*-}.toml 500" ;;
        bilstm-ink-extra-j03-lr01-500) echo "bilstm geometry posterior $out/config-ink-extra-auto-jitter03-lr01.toml 500" ;;
        seq2seq-ink-extra-auto) echo "seq2seq geometry posterior $out/config-ink-extra-auto.toml" ;;
        bilstm-ink-extra-auto) echo "bilstm geometry posterior $out/config-ink-extra-auto.toml" ;;
        *) echo "crossval.sh: unknown row $1" >&2; exit 2 ;;
    esac
}

for row in $rows; do spec "$row" > /dev/null; done

cargo build --release --quiet
bin=target/release/aggrevated
mkdir -p "$out"
# A row's config: AggreVaTeD with 4 Adam steps per iteration, ALGO more [algo] lines, PARSING
# lines of [parsing], FEATURES of [parsing.features], RECOGNIZER of [recognizer] (printf escapes).
write() {
    local file=$1 algo=$2 parsing=$3 features=$4 recognizer=$5
    {
        printf '[algo]\nname = "aggrevated"\nsteps = 4\n%b' "$algo"
        if [ -n "$parsing" ]; then printf '[parsing]\n%b' "$parsing"; fi
        if [ -n "$features" ]; then printf '[parsing.features]\n%b' "$features"; fi
        printf '[recognizer]\n%b\n' "$recognizer"
    } > "$file"
}
# Rows without a temperature in their name read the posteriors untempered, as they were
# measured before "auto" became the default.
lr01='lr_final = 0.1\n'
auto='temperature = "auto"\n'
write "$base" '' '' '' 'temperature = 1.0\n'
write "$out/config-ink.toml" '' '' '' 'ink = true\ntemperature = 1.0\n'
write "$out/config-lr01.toml" "$lr01" '' '' 'temperature = 1.0\n'
write "$out/config-t2.toml" '' '' '' 'temperature = 2.0\n'
write "$out/config-auto.toml" '' '' '' "$auto"
write "$out/config-auto-lr01.toml" "$lr01" '' '' "$auto"
write "$out/config-auto-jitter03.toml" '' 'geometry_jitter = 0.3\n' '' "$auto"
write "$out/config-auto-labels.toml" '' '' 'labels = true\n' "$auto"
write "$out/config-auto-jitter03-lr01.toml" "$lr01" 'geometry_jitter = 0.3\n' '' "$auto"
# A benchmark imported from ../shared/data/crohme into OUT/data, unless there already.
imported() {
    local d="$out/data/$1"
    if [ ! -f "$d/dataset.json" ]; then
        [ -d ../shared/data/crohme ] || { echo "crossval.sh: no ../shared/data/crohme; give --data / --extra-data" >&2; exit 1; }
        "$bin" data import-crohme ../shared/data/crohme --benchmark "$1" --out "$d" >&2
    fi
    echo "$d"
}
[ -n "$data" ] || data="$(imported crohme-equations)"
case " $rows " in
    *-extra*)
        [ -n "$extra" ] || extra="$(imported crohme-all)"
        lent() { printf 'ink = true\nextra_data = "%s"\ntemperature = %s\n' "$extra" "$1"; }
        write "$out/config-ink-extra.toml" '' '' '' "$(lent 1.0)"
        write "$out/config-ink-extra-t4.toml" '' '' '' "$(lent 4.0)"
        write "$out/config-ink-extra-auto.toml" '' '' '' "$(lent '"auto"')"
        write "$out/config-ink-extra-auto-jitter03-lr01.toml" "$lr01" 'geometry_jitter = 0.3\n' '' "$(lent '"auto"')"
        write "$out/config-ink-extra-auto-jitter03-lr01-labels.toml" "$lr01" 'geometry_jitter = 0.3\n' \
            'labels = true\n' "$(lent '"auto"')"
        for p in 3 6; do
            write "$out/config-ink-extra-auto-jitter03-lr01-labels-rs0$p.toml" "$lr01" \
                "geometry_jitter = 0.3\\nappearance_resample = 0.$p\\n" 'labels = true\n' "$(lent '"auto"')"
        done
esac

compare=()
for row in $rows; do
    read -r policy features appearance cfg row_iterations <<< "$(spec "$row")"
    dirs=""
    for seed in $seeds; do
        t0=$SECONDS
        "$bin" cv run --data "$data" --config "$cfg" --algo aggrevated --policy "$policy" \
            --features "$features" --appearance "$appearance" --seed "$seed" --iterations "${row_iterations:-$iterations}" \
            --threads 1 --jobs 2 --folds "$folds" --recognizers "$out/recognizers" \
            --out "$out/$row-s$seed"
        echo "$row seed $seed: $((SECONDS - t0)) s"
        dirs="${dirs:+$dirs,}$out/$row-s$seed"
    done
    compare+=("$row=$dirs")
done
"$bin" cv compare --target 0.924 "${compare[@]}" | tee "$out/crossval.md"
