# Opens a relume-player --gltf file in Blender and renders it from a camera,
# to check that a glTF viewer shows the relit scene (docs/player.md, "Export").
#
#   blender -b --python tools/blender/render_lit_glb.py -- LIT.glb OUT.png \
#       EYE_X,EYE_Y,EYE_Z TARGET_X,TARGET_Y,TARGET_Z [FOV_DEG] [WxH]
#
# Coordinates are the scene's (glTF: Y up); Blender's importer turns them to
# Z up, (x, y, z) -> (x, -z, y), and so does this script. Debian's Blender
# 3.4 with numpy 1.24 needs import_shading="FLAT" (its default crashes on
# numpy's removed np.bool). Cycles on the CPU, 8 samples, no denoiser (not
# in Debian's build), the "Standard" view transform: the texture's sRGB
# values come out as they are. Needs Debian's blender and python3-numpy,
# which scripts/install-deps.sh does not install (this check is optional).
import math
import sys

import bpy
import mathutils

args = sys.argv[sys.argv.index("--") + 1:]
glb, out = args[0], args[1]
eye = [float(v) for v in args[2].split(",")]
target = [float(v) for v in args[3].split(",")]
fov = float(args[4]) if len(args) > 4 else 60.0
width, height = (int(v) for v in (args[5].split("x") if len(args) > 5 else ("640", "360")))


def blender_from_gltf(p):
    return mathutils.Vector((p[0], -p[2], p[1]))


bpy.ops.wm.read_factory_settings(use_empty=True)
bpy.ops.import_scene.gltf(filepath=glb, import_shading="FLAT")
meshes = [o for o in bpy.context.scene.objects if o.type == "MESH"]
for o in meshes:
    print("relume-check: mesh %s, UV maps %s, materials %s, nodes %s" % (
        o.name, [uv.name for uv in o.data.uv_layers], [m.name for m in o.data.materials],
        sorted({n.type for m in o.data.materials for n in m.node_tree.nodes})))
camera = bpy.data.cameras.new("camera")
camera_object = bpy.data.objects.new("camera", camera)
bpy.context.scene.collection.objects.link(camera_object)
camera_object.location = blender_from_gltf(eye)
direction = blender_from_gltf(target) - camera_object.location
camera_object.rotation_euler = direction.to_track_quat("-Z", "Y").to_euler()
camera.sensor_fit = "VERTICAL"
camera.angle_y = math.radians(fov)
scene = bpy.context.scene
scene.camera = camera_object
scene.world = bpy.data.worlds.new("black")
scene.render.engine = "CYCLES"
scene.cycles.device = "CPU"
scene.cycles.samples = 8
scene.cycles.use_denoising = False
scene.render.resolution_x, scene.render.resolution_y = width, height
scene.view_settings.view_transform = "Standard"
scene.render.filepath = out
bpy.ops.render.render(write_still=True)
print("relume-check: rendered %s" % out)
