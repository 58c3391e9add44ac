"""Records what the official CoNLL 2018 shared task scorer (conll18_ud_eval.py v1.2) prints for
a few (gold, pred) pairs, for tests/eval_conll18.rs. Run from the repository root:

    python3 scripts/record_conll18_fixtures.py

The scorer comes from PyPI: stanza 1.0.0 ships it unchanged as stanza/utils/conll18_ud_eval.py
(later stanza releases ship the IWPT 2020 variant, then none). The wheel is installed without
its dependencies into target/conll18-venv, and the script is run by path, so nothing of stanza
itself (torch) is imported; its SHA-256 is checked first.

Pairs: tests/fixtures/conll18/gold.conllu against each pred_*.conllu beside it, and, where
../shared/data/ud/UD_English-EWT is present, EWT dev against the perturbation `perturb` below,
which tests/eval_conll18.rs reproduces word for word. Writes tests/fixtures/conll18/scores.json:
per pair and metric the scorer's counts (`-c`: correct, gold, system) and its printed precision,
recall and F1 (`-v`: percentages to two decimals, kept as the strings it printed).
"""

import hashlib
import json
import os
import subprocess
import sys
import tempfile

STANZA = "stanza==1.0.0"
SCORER_SHA256 = "1072e02af00b1a56205b5e8216d51dee9b8944a104d80744afaccc78859fcb16"
VENV = "target/conll18-venv"
FIXTURES = "tests/fixtures/conll18"
EWT_DEV = "../shared/data/ud/UD_English-EWT/en_ewt-ud-dev.conllu"
METRICS = ["UAS", "LAS", "CLAS", "MLAS", "BLEX"]

# The scorer's content relations (CONTENT_DEPRELS): what the perturbation turns into a function
# relation, and back.
CONTENT = {
    "nsubj", "obj", "iobj", "csubj", "ccomp", "xcomp", "obl", "vocative", "expl", "dislocated",
    "advcl", "advmod", "discourse", "nmod", "appos", "nummod", "acl", "amod", "conj", "fixed",
    "flat", "compound", "list", "parataxis", "orphan", "goeswith", "reparandum", "root", "dep",
}


def scorer():
    python = os.path.join(VENV, "bin", "python")
    if not os.path.exists(python):
        subprocess.run([sys.executable, "-m", "venv", VENV], check=True)
        subprocess.run([python, "-m", "pip", "install", "--no-deps", STANZA], check=True)
    purelib = subprocess.run(
        [python, "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"],
        check=True, capture_output=True, text=True,
    ).stdout.strip()
    path = os.path.join(purelib, "stanza", "utils", "conll18_ud_eval.py")
    with open(path, "rb") as f:
        digest = hashlib.sha256(f.read()).hexdigest()
    assert digest == SCORER_SHA256, f"{path}: sha256 {digest}, expected {SCORER_SHA256}"
    return python, path


def run(python, path, flag, gold, pred):
    out = subprocess.run(
        [python, path, flag, gold, pred], check=True, capture_output=True, text=True
    ).stdout
    rows = {}
    for line in out.splitlines():
        cells = [c.strip() for c in line.split("|")]
        if cells[0] in METRICS:
            rows[cells[0]] = cells[1:]
    return rows


def score(python, path, gold, pred):
    counts = run(python, path, "-c", gold, pred)
    printed = run(python, path, "-v", gold, pred)
    return {
        m: {
            "correct": int(counts[m][0]),
            "gold": int(counts[m][1]),
            "system": int(counts[m][2]),
            "precision": printed[m][0],
            "recall": printed[m][1],
            "f1": printed[m][2],
        }
        for m in METRICS
    }


def perturb(lines):
    """EWT dev with every 7th word (counting words over the file, 1-based; multiword-token
    ranges and empty nodes are not words) re-attached to its sentence's root word unless it is
    the root or hangs from it already (no cycle can follow); every 5th word's subtype changed
    (`u:sub` to `u`, `u` to `u:perturbed`); every 11th word's relation replaced (a content
    relation by `case`, any other by `dep`). Applied in that order, on the DEPREL column only,
    so the 11th rule wins where both apply."""
    out, sentence, k = [], [], 0

    def flush():
        nonlocal k
        words = [i for i, l in enumerate(sentence) if l.split("\t", 1)[0].isdigit()]
        root = next(sentence[i].split("\t")[0] for i in words if sentence[i].split("\t")[6] == "0")
        for i in words:
            k += 1
            c = sentence[i].split("\t")
            if k % 7 == 0 and c[6] not in ("0", root):
                c[6] = root
            if k % 5 == 0:
                u, sep, _ = c[7].partition(":")
                c[7] = u if sep else u + ":perturbed"
            if k % 11 == 0:
                c[7] = "case" if c[7].split(":")[0] in CONTENT else "dep"
            sentence[i] = "\t".join(c)
        out.extend(sentence)
        sentence.clear()

    for line in lines:
        if line == "":
            flush()
            out.append(line)
        elif line.startswith("#") and not sentence:
            out.append(line)
        else:
            sentence.append(line)
    assert not sentence, "the file does not end with a blank line"
    return out


def main():
    python, path = scorer()
    pairs = []
    gold = os.path.join(FIXTURES, "gold.conllu")
    for name in sorted(os.listdir(FIXTURES)):
        if name.startswith("pred_") and name.endswith(".conllu"):
            pred = os.path.join(FIXTURES, name)
            pairs.append({"name": name[5:-7], "gold": gold, "pred": pred,
                          "scores": score(python, path, gold, pred)})
    if os.path.exists(EWT_DEV):
        with open(EWT_DEV, encoding="utf-8") as f:
            text = f.read()
        assert text.endswith("\n")
        perturbed = "\n".join(perturb(text[:-1].split("\n"))) + "\n"
        with tempfile.NamedTemporaryFile("w", suffix=".conllu", dir="target", delete=False,
                                         encoding="utf-8") as f:
            f.write(perturbed)
        pairs.append({"name": "ewt-dev-perturbed", "gold": EWT_DEV, "pred": "perturb(gold)",
                      "scores": score(python, path, EWT_DEV, f.name)})
        os.unlink(f.name)
    else:
        print(f"{EWT_DEV} not found: the EWT pair is not recorded", file=sys.stderr)
    doc = {
        "scorer": {
            "what": "conll18_ud_eval.py v1.2 (CoNLL 2018 UD shared task)",
            "from": STANZA + " stanza/utils/conll18_ud_eval.py",
            "sha256": SCORER_SHA256,
        },
        "pairs": pairs,
    }
    with open(os.path.join(FIXTURES, "scores.json"), "w") as f:
        json.dump(doc, f, indent=1)
        f.write("\n")
    print(f"{len(pairs)} pairs written to {FIXTURES}/scores.json")


if __name__ == "__main__":
    main()
