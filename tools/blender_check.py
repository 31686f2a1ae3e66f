"""topomatch's outputs in Blender, checked as a user would load them, and a render of the pair.

    blender -b --factory-startup --python tools/blender_check.py -- DEMO_DIR OUT.png

DEMO_DIR is what `bash tools/setup.sh` leaves in build/demo/: figure_glued.vdb with its
figure_glued.levels.json, levels/level_T.ply and pictures/ (both meshes coloured by the map).
Checks, each printed as it passes; any failure exits 1:
  - the .vdb imports as a Volume (alone: no frame sequence) with grids 'sdf' and 'density', and
    the metadata Blender does not show is in the .levels.json beside it;
  - Blender's Volume to Mesh on 'density' at the .levels.json threshold of t = 0.65 gives the
    surface `topomatch levels` wrote for t = 0.65 (bounding boxes within two voxels);
  - the level and coloured PLYs import with their vertices, and the coloured ones with a
    colour attribute that is not one grey;
then renders both coloured meshes side by side with Cycles on the CPU (a material reading the
colour attribute, the view against the pair's thinnest axis, up along its longest: PLY has no
up axis and Blender's importer does not ask, so Y-up data would otherwise lie on its back), to
OUT.png.
tools/blender_render.sh runs it after the demo.
"""
import json
import os
import sys

import bpy
from mathutils import Vector

argv = sys.argv[sys.argv.index("--") + 1:] if "--" in sys.argv else []
if len(argv) != 2:
    print("usage: blender -b --factory-startup --python tools/blender_check.py -- DEMO_DIR OUT.png", file=sys.stderr)
    sys.exit(2)
demo, out_png = os.path.abspath(argv[0]), os.path.abspath(argv[1])
problems = []


def check(ok, what):
    print(("blender_check: ok: " if ok else "blender_check: FAILED: ") + what, flush=True)
    if not ok:
        problems.append(what)
    return ok


def bounds(points):
    lo = Vector((min(p[0] for p in points), min(p[1] for p in points), min(p[2] for p in points)))
    hi = Vector((max(p[0] for p in points), max(p[1] for p in points), max(p[2] for p in points)))
    return lo, hi


def import_ply(path):
    before = set(bpy.data.objects)
    bpy.ops.import_mesh.ply(filepath=path)
    new = [o for o in bpy.data.objects if o not in before]
    return new[0] if new else None


bpy.ops.wm.read_factory_settings(use_empty=True)
scene = bpy.context.scene

# The field: a Volume with both grids; its metadata beside it.
vdb = os.path.join(demo, "figure_glued.vdb")
bpy.ops.object.volume_import(filepath=vdb, directory=demo, files=[{"name": "figure_glued.vdb"}],
                             use_sequence_detection=False)
volume = bpy.context.active_object
check(volume is not None and volume.type == "VOLUME", "figure_glued.vdb imports as a Volume object")
grids = volume.data.grids
grids.load()
names = {g.name: g.data_type for g in grids}
check(grids.is_loaded and names.get("sdf") == "FLOAT" and names.get("density") == "FLOAT",
      f"its grids are sdf and density, float (Blender sees {names})")
check(volume.data.is_sequence is False, "imported alone, not as a frame sequence")
with open(os.path.join(demo, "figure_glued.levels.json")) as f:
    meta = json.load(f)
check(all(k in meta for k in ("rho", "vmax", "side", "voxel_size", "levels")),
      "figure_glued.levels.json lists side %s, rho %.4g, vmax %.4g, voxel size %.4g and %d level thresholds"
      % (meta.get("side"), meta.get("rho", 0), meta.get("vmax", 0), meta.get("voxel_size", 0), len(meta.get("levels", []))))

# Volume to Mesh at level t = 0.65's threshold: the surface `levels` wrote.
threshold = next(l["threshold"] for l in meta["levels"] if abs(l["t"] - 0.65) < 1e-9)
bpy.ops.mesh.primitive_cube_add()
holder = bpy.context.active_object
to_mesh = holder.modifiers.new("level", "VOLUME_TO_MESH")
to_mesh.object = volume
to_mesh.grid_name = "density"
to_mesh.threshold = threshold
to_mesh.resolution_mode = "GRID"
graph = bpy.context.evaluated_depsgraph_get()
made = holder.evaluated_get(graph).to_mesh()
made_points = [holder.matrix_world @ v.co for v in made.vertices]
level = import_ply(os.path.join(demo, "levels", "level_0.650.ply"))
if check(level is not None and len(level.data.vertices) > 100, "levels/level_0.650.ply imports"):
    wrote_points = [level.matrix_world @ v.co for v in level.data.vertices]
    if check(len(made_points) > 100, "Volume to Mesh on 'density' at threshold %.5g gives a surface (%d vertices)"
             % (threshold, len(made_points))):
        (a0, a1), (b0, b1) = bounds(made_points), bounds(wrote_points)
        gap = max(max(abs(a0[i] - b0[i]), abs(a1[i] - b1[i])) for i in range(3))
        check(gap <= 2 * meta["voxel_size"], "it is the t = 0.65 level: bounding boxes %.4g apart (voxel %.4g)"
              % (gap, meta["voxel_size"]))
for o in (holder, level, volume):
    if o is not None:
        bpy.data.objects.remove(o)

# The coloured pair.
pair = []
for name in ("source_colored.ply", "target_colored.ply"):
    o = import_ply(os.path.join(demo, "pictures", name))
    if not check(o is not None and len(o.data.vertices) > 100, f"pictures/{name} imports"):
        continue
    attrs = o.data.color_attributes
    if check(len(attrs) > 0, f"{name} has a colour attribute ({attrs[0].name if len(attrs) else 'none'})"):
        colours = {tuple(round(c, 3) for c in d.color[:3]) for d in attrs[0].data}
        check(len(colours) > 50, f"{name}: {len(colours)} distinct colours, not one grey")
    pair.append(o)

if len(pair) == 2:
    # Side by side along the axis that is neither the thinnest (the view) nor the longest (up).
    lo, hi = bounds([o.matrix_world @ Vector(c) for o in pair for c in o.bound_box])
    extent = hi - lo
    order = sorted(range(3), key=lambda i: extent[i])
    view, across, up = order[0], order[1], order[2]
    # Look along -view with `up` up (the figure of data/ faces +y: its front); the target to the
    # right of the source.
    forward = Vector((0, 0, 0))
    forward[view] = -1.0
    upward = Vector((0, 0, 0))
    upward[up] = 1.0
    right = forward.cross(upward)
    pair[1].location += right * (1.15 * extent[across])
    bpy.context.view_layer.update()
    material = bpy.data.materials.new("by the map")
    material.use_nodes = True
    nodes = material.node_tree.nodes
    colour = nodes.new("ShaderNodeVertexColor")
    colour.layer_name = pair[0].data.color_attributes[0].name
    bsdf = nodes["Principled BSDF"]
    bsdf.inputs["Roughness"].default_value = 0.6
    material.node_tree.links.new(colour.outputs["Color"], bsdf.inputs["Base Color"])
    for o in pair:
        o.data.materials.append(material)
        for p in o.data.polygons:
            p.use_smooth = True
    lo, hi = bounds([o.matrix_world @ Vector(c) for o in pair for c in o.bound_box])
    centre, extent = (lo + hi) / 2, hi - lo
    camera = bpy.data.objects.new("camera", bpy.data.cameras.new("camera"))
    scene.collection.objects.link(camera)
    scene.camera = camera
    camera.data.type = "ORTHO"
    camera.data.ortho_scale = 1.15 * max(extent[across], extent[up] * 16 / 9)
    eye = Vector(centre)
    eye[view] += 3 * max(extent)
    camera.location = eye
    from mathutils import Matrix
    camera.matrix_world = Matrix((
        (right[0], upward[0], -forward[0], eye[0]),
        (right[1], upward[1], -forward[1], eye[1]),
        (right[2], upward[2], -forward[2], eye[2]),
        (0, 0, 0, 1)))
    sun = bpy.data.objects.new("sun", bpy.data.lights.new("sun", "SUN"))
    scene.collection.objects.link(sun)
    sun.data.energy = 3.0
    sun.matrix_world = camera.matrix_world.copy()
    sun.matrix_world.translation = eye
    world = bpy.data.worlds.new("world")
    world.use_nodes = True
    world.node_tree.nodes["Background"].inputs["Color"].default_value = (0.9, 0.9, 0.92, 1.0)
    world.node_tree.nodes["Background"].inputs["Strength"].default_value = 0.8
    scene.world = world
    scene.render.engine = "CYCLES"
    scene.cycles.device = "CPU"
    scene.cycles.samples = 16
    scene.cycles.use_denoising = False
    scene.render.resolution_x, scene.render.resolution_y = 960, 540
    scene.render.film_transparent = False
    scene.view_settings.view_transform = "Standard"
    scene.render.filepath = out_png
    bpy.ops.render.render(write_still=True)
    check(os.path.exists(out_png) and os.path.getsize(out_png) > 10000, f"rendered {out_png}")

if problems:
    print(f"blender_check: {len(problems)} problem(s)", file=sys.stderr)
    sys.exit(1)
print("blender_check: all checks passed")
