#!/usr/bin/env python3
"""Fail when two modules of one crate import each other, directly or around a longer circle.

For every crate under crates/, each source file is a module (`a/b.rs` and `a/b/mod.rs` are
`a::b`; `lib.rs`/`main.rs` is the crate root). A module depends on another when it names it
through `crate::` (in `use` lines or in paths, tests included; comments are skipped). A
parent and its own submodules are not counted against each other (a parent declares its
children). Names the crate root defines itself (a type in `lib.rs`) make the user depend on
the root, and the root depends on the modules its own code (not its `mod`/`pub use` lines)
uses. Prints every circle (a strongly connected component) and exits 1 if there is one.

Usage: scripts/check_module_cycles.py [-v]   (-v also prints every module's dependencies)
"""

import os
import re
import sys

ROOT = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "crates")
ITEM = re.compile(
    r"^(?:pub(?:\([a-z]+\))? )?(?:struct|enum|fn|trait|type|const|static) ([A-Za-z_0-9]+)", re.M
)
REEXPORT = re.compile(r"^pub use ([a-z_0-9]+)::(\{[^}]*\}|[A-Za-z_0-9]+);", re.M | re.S)


def strip_comments(text):
    return "\n".join(l for l in text.split("\n") if not l.strip().startswith("//"))


def brace_items(text, start):
    """The top-level comma-separated items of the brace group opening at text[start]."""
    depth, items, cur = 0, [], start + 1
    for k in range(start, len(text)):
        c = text[k]
        if c == "{":
            depth += 1
        elif c == "}":
            depth -= 1
            if depth == 0:
                items.append(text[cur:k])
                return items
        elif c == "," and depth == 1:
            items.append(text[cur:k])
            cur = k + 1
    return items


def crate_paths(text):
    """Every path named through `crate::`, as tuples of segments (brace groups expanded)."""
    out = set()

    def walk(s, prefix):
        m = re.match(r"[A-Za-z_0-9:]*", s)
        head = m.group(0)
        segs = prefix + [x for x in head.split("::") if x]
        rest = s[len(head):].lstrip()
        if rest.startswith("{"):
            for item in brace_items(rest, 0):
                walk(item.strip(), segs)
        else:
            out.add(tuple(segs))

    for m in re.finditer(r"\bcrate::", text):
        walk(text[m.end():], [])
    return out


def module_name(src, path):
    parts = os.path.relpath(path, src)[:-3].split(os.sep)
    if parts[-1] in ("mod", "lib", "main"):
        parts = parts[:-1]
    return "::".join(parts) or "crate"


def crate_graph(src):
    texts = {}
    for dirpath, _, files in os.walk(src):
        for f in files:
            if f.endswith(".rs"):
                p = os.path.join(dirpath, f)
                texts[module_name(src, p)] = strip_comments(open(p, encoding="utf-8").read())
    names = set(texts)
    root = texts.get("crate", "")
    root_items = set(ITEM.findall(root))
    graph = {}
    for name, text in texts.items():
        deps = set()
        for path in crate_paths(text):
            if path and path[0] in root_items and name != "crate":
                deps.add("crate")
            for k in range(len(path), 0, -1):
                target = "::".join(path[:k])
                if target in names:
                    related = name.startswith(target + "::") or target.startswith(name + "::")
                    if target != name and not related:
                        deps.add(target)
                    break
        graph[name] = deps
    # What the crate root's own code (not its `mod` and `pub use` lines) uses.
    code = "\n".join(
        l for l in root.split("\n") if not re.match(r"\s*(pub use|use |pub mod|mod )", l)
    )
    for m in REEXPORT.finditer(root):
        for item in re.findall(r"[A-Za-z_0-9]+", m.group(2)):
            if re.search(r"\b" + item + r"\b", code):
                graph.setdefault("crate", set()).add(m.group(1))
    for name in names:
        if "::" not in name and name != "crate" and re.search(r"\b" + name + "::", code):
            graph.setdefault("crate", set()).add(name)
    return graph


def circles(graph):
    """Strongly connected components with more than one module (Tarjan)."""
    index, low, stack, on, out, counter = {}, {}, [], set(), [], [0]

    def visit(v):
        index[v] = low[v] = counter[0]
        counter[0] += 1
        stack.append(v)
        on.add(v)
        for w in sorted(graph.get(v, ())):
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
    for v in sorted(graph):
        if v not in index:
            visit(v)
    return out


def main():
    found = 0
    for crate in sorted(os.listdir(ROOT)):
        src = os.path.join(ROOT, crate, "src")
        if not os.path.isdir(src):
            continue
        graph = crate_graph(src)
        if "-v" in sys.argv:
            for m in sorted(graph):
                print(f"{crate} {m} -> {', '.join(sorted(graph[m])) or '-'}")
        for comp in circles(graph):
            found += 1
            edges = [f"{a} -> {b}" for a in comp for b in sorted(graph[a]) if b in comp]
            print(f"{crate}: modules import each other: {'; '.join(edges)}")
    print(f"{found} import circle(s)")
    return 1 if found else 0


if __name__ == "__main__":
    sys.exit(main())
