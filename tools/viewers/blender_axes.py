# Where Blender puts a Spillway file: imports each file given with Blender's own importers, on their
# default axis settings (what File > Import does), and prints the world-space bounding box of what
# each brought in, one line per file and importer:
#
#   blender -b --factory-startup --python tools/viewers/blender_axes.py -- out/surface.0000.obj out/particles.0000.ply
#   BLENDER_AXES {"file": "out/surface.0000.obj", "importer": "wm.obj_import", "min": [...], "max": [...]}
#
# Blender is Z-up. Its OBJ importers take the file as Y-up (forward -Z) and turn it Z-up; its PLY
# importer takes the file as it is. So Spillway's Z-up data lands upright from a PLY written as it is
# (up_axis: z, the default) and from an OBJ written with up_axis: y (docs/formats.md, "Axes and units").
# tests/test_viewers_axes.cpp and tools/check_viewers.sh read these lines.
import bpy, json, os, sys
from mathutils import Vector

files = sys.argv[sys.argv.index("--") + 1:] if "--" in sys.argv else []
if not files:
    raise SystemExit("usage: blender -b --factory-startup --python blender_axes.py -- FILE.obj|FILE.ply ...")

# Blender 3.4 has two OBJ importers: the C++ one of File > Import (3.2+) and the legacy Python add-on.
IMPORTERS = {".obj": [("wm.obj_import", lambda f: bpy.ops.wm.obj_import(filepath=f)),
                      ("import_scene.obj", lambda f: bpy.ops.import_scene.obj(filepath=f))],
             ".ply": [("import_mesh.ply", lambda f: bpy.ops.import_mesh.ply(filepath=f))]}

for path in files:
    for name, run in IMPORTERS[os.path.splitext(path)[1].lower()]:
        bpy.ops.wm.read_factory_settings(use_empty=True)
        run(os.path.abspath(path))
        corners = [o.matrix_world @ Vector(c) for o in bpy.data.objects for c in o.bound_box]
        if not corners:
            raise SystemExit(f"{path}: {name} imported nothing")
        low = [min(c[i] for c in corners) for i in range(3)]
        high = [max(c[i] for c in corners) for i in range(3)]
        print("BLENDER_AXES", json.dumps({"file": path, "importer": name, "min": low, "max": high}), flush=True)
