# Imports a frame-numbered mesh sequence written by Spillway (surface.0000.ply, surface.0001.ply,
# ... or .obj) into Blender 3.4+ as an animation: one object per file, each visible only on its
# own frame (keyed hide_viewport / hide_render), in a collection named after the sequence.
#
#   blender --python tools/viewers/blender_import_sequence.py -- graphs/out/river/surface.0000.ply
#   blender -b scene.blend --python tools/viewers/blender_import_sequence.py -- DIR/surface.0000.ply [FIRST_FRAME] [--up-axis y]
#
# The file given is any file of the sequence; the number before the extension is the frame.
# FIRST_FRAME (default: the sequence's own numbers) is the scene frame of its first file.
# --up-axis is the Writer's `up_axis` the files were written with (default z, the Writer's default):
# either way the water lands upright in Blender (Z-up), whatever the importer assumes.
import bpy, math, os, re, sys

args = sys.argv[sys.argv.index("--") + 1:] if "--" in sys.argv else []
up_axis = "z"
if "--up-axis" in args:
    i = args.index("--up-axis")
    up_axis = args[i + 1] if i + 1 < len(args) else ""
    del args[i:i + 2]
if not args or up_axis not in ("z", "y"):
    raise SystemExit("usage: blender --python blender_import_sequence.py -- FILE_OF_THE_SEQUENCE [FIRST_FRAME] "
                     "[--up-axis z|y]")
path = os.path.abspath(args[0])
folder, name = os.path.split(path)
m = re.match(r"^(.*?)(\d+)(\.(ply|obj))$", name, re.IGNORECASE)
if not m:
    raise SystemExit(f"{name}: expected a name like surface.0000.ply (a frame number before .ply or .obj)")
stem, digits, ext = m.group(1), m.group(2), m.group(3)
pattern = re.compile("^" + re.escape(stem) + r"(\d+)" + re.escape(ext) + "$", re.IGNORECASE)
files = sorted((int(pm.group(1)), f) for f in os.listdir(folder) if (pm := pattern.match(f)))
offset = int(args[1]) - files[0][0] if len(args) > 1 else 0

collection = bpy.data.collections.new(stem.rstrip("._-") or "sequence")
bpy.context.scene.collection.children.link(collection)
for number, f in files:
    before = set(bpy.data.objects)
    if ext.lower() == ".ply":  # taken as it is: a Y-up file needs turning back up
        bpy.ops.import_mesh.ply(filepath=os.path.join(folder, f))
    elif up_axis == "z":  # the OBJ importer assumes Y-up unless told
        bpy.ops.import_scene.obj(filepath=os.path.join(folder, f), axis_forward="Y", axis_up="Z")
    else:
        bpy.ops.import_scene.obj(filepath=os.path.join(folder, f))
    frame = number + offset
    for obj in set(bpy.data.objects) - before:
        if ext.lower() == ".ply" and up_axis == "y":
            obj.rotation_euler[0] += math.pi / 2  # file (x, y, z) -> Blender (x, -z, y)
        for c in list(obj.users_collection):
            c.objects.unlink(obj)
        collection.objects.link(obj)
        for f_key, hidden in ((frame - 1, True), (frame, False), (frame + 1, True)):
            obj.hide_viewport = obj.hide_render = hidden
            obj.keyframe_insert("hide_viewport", frame=f_key)
            obj.keyframe_insert("hide_render", frame=f_key)
        for fc in obj.animation_data.action.fcurves:
            for kp in fc.keyframe_points:
                kp.interpolation = "CONSTANT"
scene = bpy.context.scene
scene.frame_start = files[0][0] + offset
scene.frame_end = files[-1][0] + offset
print(f"SEQUENCE_IMPORTED {len(files)} files as frames {scene.frame_start}..{scene.frame_end} in collection '{collection.name}'")
