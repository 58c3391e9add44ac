#!/usr/bin/env bash
# Speed side by side with PyTorch on the same networks and the same batch: one regular and one
# natural AggreVaTeD iteration of the dual-LSTM seq2seq and of the MLP[1000] policy, K = 50
# episodes of 8-12 symbols (16-24 decoder steps), at one thread and at two.
#
#   scripts/bench_reference.sh [--json] [--quick] [--repeats N] [--rounds R] [--out DIR] [--python PY]
#
# - Ours: `aggrevated bench reference` writes the fixed batch, the parameters and what we
#   compute on them into DIR/fixture, then times our iterations (RAYON_NUM_THREADS=1, then 2).
# - Theirs: scripts/reference/torch_reference.py rebuilds the same networks in PyTorch from the
#   fixture, checks that the loss, gradient, score vectors and natural direction agree (relative
#   error below 1e-3, or the script fails), and times the same iterations
#   (torch.set_num_threads(1), then 2). The runs alternate, ours then theirs, at each count, for
#   R rounds (default 3); each figure is the median over the rounds of each run's median of N
#   repeats (default 5), and each ratio is the ratio of those medians, with its range over the
#   rounds (a shared machine's speed drifts between minutes).
# - PyTorch: PY (default: target/reference-venv/bin/python, a virtual environment this script
#   creates with `pip install torch numpy` when it is missing; several GB with the CUDA wheels).
# - --quick: tiny sizes and one repeat (checks the pipeline, not the speed).
#
# Prints, with --json, one object: {"regular_seq2seq", "natural_seq2seq", "regular_mlp",
# "natural_mlp"}, each theirs / ours in wall time at two threads (above 1: we are faster), and
# "detail" with every time, both thread counts and the agreement checks. Writes the same object
# to DIR/ratios.json (default DIR: results/reference).
set -euo pipefail

cd "$(dirname "$0")/.."
json=0
quick=0
repeats=5
rounds=3
out=results/reference
py=""
while [ $# -gt 0 ]; do
    case "$1" in
        --json) json=1 ;;
        --quick) quick=1 ;;
        --repeats) repeats="${2:?--repeats needs a count}"; shift ;;
        --rounds) rounds="${2:?--rounds needs a count}"; shift ;;
        --out) out="${2:?--out needs a folder}"; shift ;;
        --python) py="${2:?--python needs an interpreter}"; shift ;;
        *) echo "bench_reference.sh: unknown option $1" >&2; exit 2 ;;
    esac
    shift
done

if [ -z "$py" ]; then
    py=target/reference-venv/bin/python
    if ! [ -x "$py" ] || ! "$py" -c 'import torch, numpy' 2>/dev/null; then
        echo "bench_reference.sh: installing PyTorch into target/reference-venv" >&2
        python3 -m venv target/reference-venv
        target/reference-venv/bin/pip install --quiet torch numpy >&2
    fi
fi
"$py" -c 'import torch, numpy' || { echo "bench_reference.sh: $py cannot import torch and numpy" >&2; exit 1; }

cargo build --release --quiet
bin=target/release/aggrevated
mkdir -p "$out"
size=()
if [ "$quick" = 1 ]; then
    size=(--smoke)
    repeats=1
    rounds=1
fi
for r in $(seq 1 "$rounds"); do
    for t in 1 2; do
        echo "bench_reference.sh: round $r, ours, $t thread(s)" >&2
        RAYON_NUM_THREADS=$t "$bin" bench reference --out "$out/fixture" --json \
            --repeats "$repeats" "${size[@]}" > "$out/ours-$t-$r.json"
        echo "bench_reference.sh: round $r, PyTorch, $t thread(s)" >&2
        "$py" scripts/reference/torch_reference.py "$out/fixture" --threads "$t" \
            --repeats "$repeats" > "$out/theirs-$t-$r.json"
    done
done

python3 - "$out" "$json" "$rounds" <<'EOF'
import json, statistics, sys
out, as_json, rounds = sys.argv[1], sys.argv[2] == "1", int(sys.argv[3])
R = range(1, rounds + 1)
ours = {t: [json.load(open(f"{out}/ours-{t}-{r}.json")) for r in R] for t in (1, 2)}
theirs = {t: [json.load(open(f"{out}/theirs-{t}-{r}.json")) for r in R] for t in (1, 2)}
TOLERANCE = 1e-3
bad = [f"{net}.{k} {v:.2e}" for runs in theirs.values() for run in runs
       for net, c in run["checks"].items() for k, v in c.items() if not v <= TOLERANCE]
med = statistics.median
def fig(side, t, net, key):
    return med([run[net][key] for run in side[t]])
def ratio(t, kind, net):
    return fig(theirs, t, net, f"{kind}_ms") / fig(ours, t, net, f"{kind}_ms")
result = {f"{kind}_{net}": ratio(2, kind, net)
          for net in ("seq2seq", "mlp") for kind in ("regular", "natural")}
detail = {"torch": theirs[2][0]["torch"], "checks": theirs[2][0]["checks"],
          "tolerance": TOLERANCE, "rounds": rounds}
for t in (1, 2):
    for net in ("seq2seq", "mlp"):
        d = {}
        for kind in ("regular", "natural"):
            d[f"ours_{kind}_ms"] = fig(ours, t, net, f"{kind}_ms")
            d[f"theirs_{kind}_ms"] = fig(theirs, t, net, f"{kind}_ms")
            d[f"ratio_{kind}"] = d[f"theirs_{kind}_ms"] / d[f"ours_{kind}_ms"]
            per = [b[net][f"{kind}_ms"] / a[net][f"{kind}_ms"] for a, b in zip(ours[t], theirs[t])]
            d[f"ratio_{kind}_range"] = [min(per), max(per)]
            d[f"ours_{kind}_phases_ms"] = [med([run[net][f"{kind}_phases_ms"][i] for run in ours[t]])
                                           for i in range(3)]
        d["theirs_rollout_ms"] = fig(theirs, t, net, "rollout_ms")
        d["theirs_natural_ms_by_scores"] = {
            m: med([run[net]["natural_ms_by_scores"][m] for run in theirs[t]])
            for m in theirs[t][0][net]["natural_ms_by_scores"]}
        detail[f"{net}_threads{t}"] = d
detail["config"] = ours[2][0]["config"]
result["detail"] = detail
json.dump(result, open(f"{out}/ratios.json", "w"), indent=1)
if as_json:
    print(json.dumps(result))
else:
    print(f"PyTorch {detail['torch']}; agreement within {TOLERANCE:g}: {'yes' if not bad else 'NO'}")
    print(f"{'network':<9}{'threads':>8}{'iteration':>10}{'ours ms':>10}{'torch ms':>10}{'torch/ours':>11}  range over {rounds} round(s)")
    for net in ("seq2seq", "mlp"):
        for t in (1, 2):
            d = detail[f"{net}_threads{t}"]
            for kind in ("regular", "natural"):
                print(f"{net:<9}{t:>8}{kind:>10}{d[f'ours_{kind}_ms']:>10.1f}"
                      f"{d[f'theirs_{kind}_ms']:>10.1f}{d[f'ratio_{kind}']:>11.2f}"
                      f"  {d[f'ratio_{kind}_range'][0]:.2f}-{d[f'ratio_{kind}_range'][1]:.2f}")
if bad:
    print("bench_reference.sh: the reference disagrees: " + ", ".join(bad), file=sys.stderr)
    sys.exit(1)
EOF
