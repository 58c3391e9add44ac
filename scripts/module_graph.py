#!/usr/bin/env python3
"""Module dependency check: folder-level cycles under src/, file-level cycles inside the
folders named on the command line (default: imitation nn), imports of the imitation core that
leave it, and source files over a line limit. Exits 1 when any is found.

    scripts/module_graph.py [--max-lines 600] [FOLDER ...]
"""
import re
import sys
from pathlib import Path

SRC = Path(__file__).resolve().parent.parent / "src"
TOP_FILES = {"error", "io", "process", "lib", "main"}
# Files that are data tables, allowed over the line limit.
DATA_TABLES = {"algebra/synth/allographs.rs"}


def module_of(path):
    rel = path.relative_to(SRC).with_suffix("")
    parts = list(rel.parts)
    if parts[-1] == "mod":
        parts = parts[:-1]
    return parts


def file_of(parts):
    """The source file that defines module path `parts`, or None."""
    for n in range(len(parts), 0, -1):
        base = SRC.joinpath(*parts[:n])
        for cand in (base.with_suffix(".rs"), base / "mod.rs"):
            if cand.exists():
                return cand
    return None


def strip_comments(text):
    text = re.sub(r"/\*.*?\*/", "", text, flags=re.S)
    return "\n".join(line.split("//")[0] for line in text.splitlines())


def references(path):
    """Module paths (lists) that the file names through crate:: or super::."""
    me = module_of(path)
    text = strip_comments(path.read_text())
    out = []
    # Expand `use crate::a::{b, c::d}` one level; `crate::a::b` elsewhere.
    for m in re.finditer(r"\b(crate|super)((?:::\w+)+)(::\{([^{}]*)\})?", text):
        head, tail, group = m.group(1), m.group(2), m.group(4)
        segs = [s for s in tail.split("::") if s]
        base = [] if head == "crate" else me[:-1]
        while head == "super" and segs and segs[0] == "super":
            base, segs = base[:-1], segs[1:]
        paths = [base + segs]
        if group is not None:
            paths = [base + segs + [g.strip().split("::")[0]] for g in group.split(",") if g.strip()]
        out.extend(paths)
    for m in re.finditer(r"\bcrate::\{([^{}]*)\}", text):
        out.extend([[g.strip().split("::")[0]] for g in m.group(1).split(",") if g.strip()])
    return out


def graph():
    files = sorted(SRC.rglob("*.rs"))
    edges = {}
    for f in files:
        deps = set()
        for ref in references(f):
            target = file_of(ref)
            if target and target != f:
                deps.add(target)
        edges[f] = deps
    return edges


def folder(f):
    rel = f.relative_to(SRC)
    return rel.parts[0] if len(rel.parts) > 1 else rel.stem


def cycles(nodes, edges):
    """Strongly connected components with more than one node (Tarjan)."""
    index, low, stack, on, out = {}, {}, [], set(), []
    counter = [0]

    def visit(v):
        index[v] = low[v] = counter[0]
        counter[0] += 1
        stack.append(v)
        on.add(v)
        for w in edges.get(v, ()):
            if w not in nodes:
                continue
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                out.append(sorted(comp))

    sys.setrecursionlimit(10000)
    for v in sorted(nodes):
        if v not in index:
            visit(v)
    return out


def main():
    args = sys.argv[1:]
    max_lines = 600
    if "--max-lines" in args:
        i = args.index("--max-lines")
        max_lines = int(args[i + 1])
        del args[i : i + 2]
    inner = args or ["imitation", "nn"]
    edges = graph()
    bad = 0
    fedges = {}
    for f, deps in edges.items():
        for d in deps:
            a, b = folder(f), folder(d)
            if a != b and a not in TOP_FILES and b not in TOP_FILES:
                fedges.setdefault(a, set()).add(b)
    for comp in cycles(set(fedges) | {b for v in fedges.values() for b in v}, fedges):
        bad += 1
        print("folder cycle:", " <-> ".join(comp))
        for a in comp:
            for b in sorted(fedges.get(a, ())):
                if b in comp:
                    who = sorted(str(f.relative_to(SRC)) for f, ds in edges.items()
                                 if folder(f) == a and any(folder(d) == b for d in ds))
                    print(f"  {a} -> {b}: {', '.join(who)}")
    for name in inner:
        nodes = {f for f in edges if folder(f) == name}
        for comp in cycles(nodes, edges):
            bad += 1
            print(f"file cycle in {name}/:", ", ".join(str(f.relative_to(SRC)) for f in comp))
    for f, deps in sorted(edges.items()):
        if folder(f) == "imitation":
            for d in sorted(deps):
                if folder(d) not in ("imitation", "nn") and folder(d) not in TOP_FILES:
                    bad += 1
                    print(f"imitation imports an application: {f.relative_to(SRC)} -> {d.relative_to(SRC)}")
    for f in sorted(SRC.rglob("*.rs")):
        n = sum(1 for _ in f.open())
        rel = str(f.relative_to(SRC))
        if n > max_lines and rel not in DATA_TABLES:
            bad += 1
            print(f"over {max_lines} lines: {rel} ({n})")
    print(f"{len(edges)} files, {sum(map(len, edges.values()))} file dependencies, "
          f"{len(fedges)} folders; {bad} problems")
    sys.exit(1 if bad else 0)


if __name__ == "__main__":
    main()
