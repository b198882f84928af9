# The files tools/check_viewers.sh opens in Blender and ParaView: three endless river frames as
# particle PLY and VTK XML PolyData (.vtp), mesh PLY and OBJ, density and level-set VDB (needs the
# main job's database).
spillway: 1
frames: 0:2
nodes:
  db:
    type: GroupDB
    params: {file: ../../graphs/out/river/database.h5}
  similarity:
    type: Similarity
    inputs: {db: db.db}
  sequence:
    type: MarkovSequencer
    inputs: {db: db.db, similarity: similarity.similarity}
  endless:
    type: FrameAssembly
    inputs: {db: db.db, sequence: sequence.sequence}
  surface:
    type: MarchingCubes
    inputs: {particles: endless.particles}
    params: {keep_density: true, keep_level_set: true}
  particles_ply:
    type: Writer
    inputs: {value: endless.particles}
    params: {path: "out/particles.{frame:04d}.ply"}
  particles_vtp:
    type: Writer
    inputs: {value: endless.particles}
    params: {path: "out/particles.{frame:04d}.vtp"}
  mesh_ply:
    type: Writer
    inputs: {value: surface.mesh}
    params: {path: "out/surface.{frame:04d}.ply"}
  mesh_obj:
    type: Writer
    inputs: {value: surface.mesh}
    params: {path: "out/surface.{frame:04d}.obj"}
  mesh_obj_y_up:   # for Blender's OBJ importers, which take OBJ as Y-up (tools/viewers/blender_axes.py)
    type: Writer
    inputs: {value: surface.mesh}
    params: {path: "out/surface_y_up.{frame:04d}.obj", up_axis: y}
  density_vdb:
    type: Writer
    inputs: {value: surface.density}
    params: {path: "out/density.{frame:04d}.vdb"}
  level_set_vdb:
    type: Writer
    inputs: {value: surface.level_set}
    params: {path: "out/level_set.{frame:04d}.vdb"}
outputs: [particles_ply, particles_vtp, mesh_ply, mesh_obj, mesh_obj_y_up, density_vdb, level_set_vdb]
