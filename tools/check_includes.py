#!/usr/bin/env python3
"""Checks the house rules for includes (docs/architecture.md, "Who may use whom").

- No relative include ("../") anywhere in the sources: a file of another folder is reached through a
  public include root as <spillway/…> (core), <spillway/FAMILY/…> (a node family) or
  <spillway/common/…>, which a target sees only when it links that library.
- core/ includes no family: the engine knows nothing of water.
- A family includes only core, common and its own folder: families meet through core types.
- No include names a family folder other than through <spillway/…> ("database/blend.hpp").

Usage: check_includes.py [ROOT]   (exit 1 with one line per violation, file:line)
"""
import os
import re
import sys

FAMILIES = {"io", "sph", "database", "surface", "preview"}
INCLUDE = re.compile(r'^\s*#\s*include\s*[<"]([^>"]+)[>"]')


def sources(root, folders):
    for folder in folders:
        for dirpath, _, files in os.walk(os.path.join(root, folder)):
            for name in files:
                if name.endswith((".cpp", ".hpp", ".h", ".cc")):
                    yield os.path.join(dirpath, name)


def violations(root):
    out = []
    for path in sources(root, ["core", "nodes", "runner", "tests", "bench", "docs/examples"]):
        rel = os.path.relpath(path, root)
        parts = rel.split(os.sep)
        family = parts[1] if parts[0] == "nodes" and len(parts) > 2 else None
        with open(path, encoding="utf-8", errors="replace") as f:
            for number, line in enumerate(f, 1):
                m = INCLUDE.match(line)
                if not m:
                    continue
                target = m.group(1)
                where = f"{rel}:{number}"
                if target.startswith("../") or "/../" in target:
                    out.append(f"{where}: relative include '{target}': include it as <spillway/…> through the "
                               "library that holds it")
                    continue
                used = target.split("/")
                if len(used) >= 2 and used[0] in FAMILIES | {"common"}:
                    out.append(f"{where}: '{target}' reaches into a family folder: include it as "
                               f"<spillway/{target}> through the family's library")
                    continue
                if len(used) >= 3 and used[0] == "spillway" and used[1] in FAMILIES:
                    if parts[0] == "core":
                        out.append(f"{where}: core includes the {used[1]} family ('{target}'); the engine "
                                   "knows no family")
                    elif family is not None and family != "common" and used[1] != family:
                        out.append(f"{where}: the {family} family includes the {used[1]} family ('{target}'); "
                                   "families meet only through core types")
    return out


def main():
    root = sys.argv[1] if len(sys.argv) > 1 else os.path.join(os.path.dirname(__file__), "..")
    found = violations(os.path.abspath(root))
    for v in found:
        print(v)
    if found:
        print(f"check_includes: {len(found)} violation(s)", file=sys.stderr)
        return 1
    print("check_includes: no relative or cross-family includes")
    return 0


if __name__ == "__main__":
    sys.exit(main())
