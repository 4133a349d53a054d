"""Run inside Blender (``blender -b --factory-startup --python blender_check.py -- IN.glb OUT.json``):
import a glb with Blender's own glTF importer and write what it made of the animation:
shape-key curves (name -> [[frame, value], ...]) and object rotation curves."""

import json
import sys

import bpy
import numpy

# Debian 12's Blender 3.4 glTF importer still uses numpy aliases that numpy 1.24 removed
# (np.bool ...): restore them for this process so Blender's own importer runs.
for _alias, _type in (("bool", bool), ("int", int), ("float", float), ("object", object)):
    if _alias not in numpy.__dict__:
        setattr(numpy, _alias, _type)

args = sys.argv[sys.argv.index("--") + 1:]
src, out = args[0], args[1]
bpy.ops.wm.read_factory_settings(use_empty=True)
bpy.ops.import_scene.gltf(filepath=src)
scene = bpy.context.scene
result = {"fps": scene.render.fps / scene.render.fps_base, "shape_keys": {}, "rotations": {}, "objects": []}
for obj in bpy.data.objects:
    result["objects"].append(obj.name)
    keys = obj.data.shape_keys if obj.type == "MESH" and obj.data else None
    if keys is not None:
        result.setdefault("key_blocks", {})[obj.name] = [k.name for k in keys.key_blocks]
        ad = keys.animation_data
        if ad and ad.action:
            for fc in ad.action.fcurves:
                name = fc.data_path.split('"')[1] if '"' in fc.data_path else fc.data_path
                result["shape_keys"][name] = [list(k.co) for k in fc.keyframe_points]
    ad = obj.animation_data
    if ad and ad.action:
        for fc in ad.action.fcurves:
            if fc.data_path == "rotation_quaternion":
                result["rotations"].setdefault(obj.name, {})[fc.array_index] = [list(k.co) for k in fc.keyframe_points]
with open(out, "w") as f:
    json.dump(result, f)
print("blender_check: ok")
