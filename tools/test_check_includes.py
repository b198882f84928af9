#!/usr/bin/env python3
"""Self-test of check_includes.py: it finds each kind of violation in a made-up tree, and none in this one."""
import os
import sys
import tempfile

sys.path.insert(0, os.path.dirname(__file__))
import check_includes  # noqa: E402

FILES = {
    "nodes/surface/a.cpp": '#include "../preview/image.hpp"\n#include "spillway/mesh.hpp"\n',
    "nodes/preview/b.cpp": '#include "spillway/surface/density_grid.hpp"\n#include "spillway/preview/image.hpp"\n',
    "core/src/c.cpp": '#include <spillway/database/group_db.hpp>\n',
    "tests/t.cpp": '#include "../nodes/sph/solver.hpp"\n#include "spillway/sph/solver.hpp"\n',
    "bench/b.cpp": '#include "database/blend.hpp"\n',
}

with tempfile.TemporaryDirectory() as root:
    for rel, text in FILES.items():
        os.makedirs(os.path.dirname(os.path.join(root, rel)), exist_ok=True)
        with open(os.path.join(root, rel), "w") as f:
            f.write(text)
    found = check_includes.violations(root)
    expected = ["nodes/surface/a.cpp:1", "nodes/preview/b.cpp:1", "core/src/c.cpp:1", "tests/t.cpp:1", "bench/b.cpp:1"]
    where = sorted(v.split(": ")[0] for v in found)
    assert where == sorted(expected), found

tree = os.path.abspath(os.path.join(os.path.dirname(__file__), ".."))
real = check_includes.violations(tree)
assert not real, "\n".join(real)
print("check_includes finds relative, folder-path, cross-family and core-to-family includes; this tree has none")
