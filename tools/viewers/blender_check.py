import bpy, sys, os, glob
out = sys.argv[sys.argv.index("--") + 1]
res = {}
bpy.ops.wm.read_factory_settings(use_empty=True)
# one mesh frame, PLY and OBJ
bpy.ops.import_mesh.ply(filepath=os.path.join(out, "surface.0001.ply"))
o = bpy.context.selected_objects[0]; res["ply_mesh"] = (len(o.data.vertices), len(o.data.polygons))
bpy.ops.import_scene.obj(filepath=os.path.join(out, "surface.0001.obj"))
o = bpy.context.selected_objects[0]; res["obj_mesh"] = (len(o.data.vertices), len(o.data.polygons))
bpy.ops.import_mesh.ply(filepath=os.path.join(out, "particles.0001.ply"))
o = bpy.context.selected_objects[0]; res["ply_points"] = (len(o.data.vertices), len(o.data.polygons))
# volume sequences
for name in ["density", "level_set"]:
    files = sorted(os.path.basename(f) for f in glob.glob(os.path.join(out, name + ".*.vdb")))
    bpy.ops.object.volume_import(filepath=os.path.join(out, files[0]), directory=out,
                                 files=[{"name": f} for f in files])
    v = bpy.context.selected_objects[0].data
    v.grids.load()
    res[name] = dict(is_sequence=v.is_sequence, frames=v.frame_duration, grids=[g.name for g in v.grids])
print("BLENDER_RESULT", res)

# the mesh sequence as an animation (tools/viewers/blender_import_sequence.py)
bpy.ops.wm.read_factory_settings(use_empty=True)
here = os.path.dirname(os.path.abspath(__file__))
sys.argv = [sys.argv[0], "--", os.path.join(out, "surface.0000.ply")]
exec(compile(open(os.path.join(here, "blender_import_sequence.py")).read(), "blender_import_sequence.py", "exec"))
seen = []
for f in range(bpy.context.scene.frame_start, bpy.context.scene.frame_end + 1):
    bpy.context.scene.frame_set(f)
    seen.append([o.name for o in bpy.data.objects if not o.hide_render])
print("BLENDER_RESULT sequence", {"frames": len(seen), "visible_per_frame": [len(v) for v in seen],
                                  "distinct": len({tuple(v) for v in seen})})
