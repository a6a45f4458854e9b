#!/usr/bin/env python3
"""The house's shape, checked over `src/`: which module imports which (every `crate::` path
outside tests and comments), and how long files and functions are.

It reports
- every cycle among modules (a module is a file; `a/mod.rs` is `a`, and a path into `a` that names
  no file of it names `a` itself);
- every stage importing a later layer (the layers of docs/DESIGN.md, in LAYERS below);
- every file over 450 lines outside its `#[cfg(test)]` items, and every function over 100 lines.

`python3 tools/check_layers.py` prints what it finds and exits 1 when anything breaks a rule;
`--graph` prints the module graph as `module -> imported, ...` lines.
"""

import argparse
import pathlib
import re
import sys

ROOT = pathlib.Path(__file__).resolve().parents[1]
SRC = ROOT / "src"

# Top-level modules from the bottom layer up. A module may import its own layer or a lower one.
LAYERS = [
    {"error", "output", "json_layout", "numeric", "similarity", "palette", "provenance", "progress", "ffmpeg",
     "farm", "colour", "unionfind", "bounds", "profile"},
    {"model"},
    {"usd"},
    {"footage"},
    {"mask"},
    {"track"},
    {"cluster"},
    {"skeleton"},
    {"report"},
    {"mesh"},
    {"plant"},
    {"skin"},
    {"render"},
    {"author"},
    {"synth"},
    {"pipeline"},
    {"cli"},
    {"lib", "main"},
]
MAX_FILE_LINES = 450
MAX_FUNCTION_LINES = 100


def module_name(path):
    parts = list(path.relative_to(SRC).with_suffix("").parts)
    if parts[-1] == "mod":
        parts.pop()
    return "::".join(parts) if parts else "lib"


def test_mask(text):
    """For each line of the file: whether it belongs to a `#[cfg(test)]` item."""
    mask = []
    skip_depth = None
    pending_test = False
    for line in text.split("\n"):
        code = re.sub(r"//.*", "", line)
        if skip_depth is not None:
            skip_depth += code.count("{") - code.count("}")
            mask.append(True)
            if skip_depth <= 0:
                skip_depth = None
            continue
        if code.strip().startswith("#[cfg(test)]"):
            pending_test = True
            mask.append(True)
            continue
        if pending_test:
            mask.append(True)
            if code.strip().startswith("#[") or not code.strip():
                continue
            pending_test = False
            depth = code.count("{") - code.count("}")
            if depth > 0:
                skip_depth = depth
            continue
        mask.append(False)
    return mask


def strip_tests_and_comments(text):
    """The file's lines with `#[cfg(test)]` items and comments blanked out (kept as empty
    lines, so line numbers hold)."""
    lines = text.split("\n")
    return ["" if test else re.sub(r"//.*", "", line) for line, test in zip(lines, test_mask(text))]


def crate_paths(code_lines, module):
    """Every `crate::...` and `super::...` path in the code of `module`, `use` groups expanded,
    as paths from the crate's root."""
    text = "\n".join(code_lines)
    paths = []
    for m in re.finditer(r"\bcrate::", text):
        paths.extend(expand(text, m.end(), []))
    parent = module.split("::")[:-1] if module != "lib" else []
    for m in re.finditer(r"(?<![:\w])super::", text):
        paths.extend(expand(text, m.end(), list(parent)))
    return paths


def expand(text, i, prefix):
    """The paths starting at text[i:] (after `crate::` and `prefix`), braces expanded."""
    out = []
    name = re.match(r"[A-Za-z_][A-Za-z0-9_]*", text[i:])
    if text[i:].startswith("{"):
        depth, j, start = 0, i, i + 1
        items = []
        while j < len(text):
            c = text[j]
            if c == "{":
                depth += 1
            elif c == "}":
                depth -= 1
                if depth == 0:
                    items.append((start, j))
                    break
            elif c == "," and depth == 1:
                items.append((start, j))
                start = j + 1
            j += 1
        for a, _b in items:
            k = a
            while k < len(text) and text[k] in " \n\t":
                k += 1
            out.extend(expand(text, k, prefix))
        return out
    if not name:
        return [prefix] if prefix else []
    word = name.group(0)
    j = i + len(word)
    if text[j:j + 2] == "::":
        return expand(text, j + 2, prefix + [word])
    return [prefix + [word]]


def target_module(path, modules):
    """The longest prefix of `path` that is a module."""
    for n in range(len(path), 0, -1):
        name = "::".join(path[:n])
        if name in modules:
            return name
    return None


def layer_of(module):
    top = module.split("::")[0]
    for k, layer in enumerate(LAYERS):
        if top in layer:
            return k
    return None


def graph():
    files = sorted(SRC.rglob("*.rs"))
    modules = {module_name(f): f for f in files}
    edges = {m: set() for m in modules}
    stripped = {}
    for m, f in modules.items():
        code = strip_tests_and_comments(f.read_text())
        stripped[m] = code
        if f.name.endswith("tests.rs") or f.stem == "tests":
            continue
        for p in crate_paths(code, m):
            t = target_module(p, modules)
            if t and t != m:
                edges[m].add(t)
    return modules, edges, stripped


def cycles(edges):
    """Strongly connected components of more than one module (Tarjan)."""
    index, low, stack, on, out = {}, {}, [], set(), []
    counter = [0]

    def visit(v):
        index[v] = low[v] = counter[0]
        counter[0] += 1
        stack.append(v)
        on.add(v)
        for w in sorted(edges[v]):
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
    for v in sorted(edges):
        if v not in index:
            visit(v)
    return out


def long_functions(code):
    """(name, first line, length) of every function longer than the limit."""
    out = []
    for k, line in enumerate(code):
        m = re.match(r"^(\s*)(pub(\([^)]*\))?\s+)?(const\s+)?(unsafe\s+)?fn\s+(\w+)", line)
        if not m:
            continue
        indent = m.group(1)
        depth, opened = 0, False
        for j in range(k, len(code)):
            depth += code[j].count("{") - code[j].count("}")
            if "{" in code[j]:
                opened = True
            if not opened and code[j].rstrip().endswith(";"):
                break
            if opened and depth <= 0:
                length = j - k + 1
                if length > MAX_FUNCTION_LINES:
                    out.append((m.group(6), k + 1, length))
                break
    return out


def problems():
    modules, edges, stripped = graph()
    found = []
    for comp in cycles(edges):
        found.append("cycle: " + " <-> ".join(comp))
    for m in sorted(edges):
        lm = layer_of(m)
        for t in sorted(edges[m]):
            lt = layer_of(t)
            if lm is not None and lt is not None and lt > lm:
                found.append(f"layer: {m} imports {t}, a later layer")
    for m, f in sorted(modules.items()):
        code = stripped[m]
        if f.name.endswith("tests.rs") or f.stem == "tests":
            continue
        text = f.read_text()
        n = sum(1 for test in test_mask(text.rstrip("\n")) if not test)
        if n > MAX_FILE_LINES:
            found.append(f"size: {f.relative_to(ROOT)} has {n} lines of code (at most {MAX_FILE_LINES})")
        for name, line, length in long_functions(code):
            found.append(f"size: {f.relative_to(ROOT)}:{line} fn {name} is {length} lines "
                         f"(at most {MAX_FUNCTION_LINES})")
    unknown = sorted({m.split("::")[0] for m in modules if layer_of(m) is None})
    for top in unknown:
        found.append(f"layer: top-level module {top} is in no layer of tools/check_layers.py")
    return found


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--graph", action="store_true", help="print the module graph")
    args = ap.parse_args()
    if args.graph:
        _, edges, _ = graph()
        for m in sorted(edges):
            print(f"{m} -> {', '.join(sorted(edges[m]))}")
        return 0
    found = problems()
    for p in found:
        print(p)
    print(f"{len(found)} problem(s)")
    return 1 if found else 0


if __name__ == "__main__":
    sys.exit(main())
