// Graphs that several tests run: the text of their shared nodes, to which each test adds the
// Writers (or Previews) it reads back and its `outputs:`.
#pragma once

#include <string>

namespace spillway::testing {

/// A block of water 0.4 m along x, 0.2 m along y and 0.1 m deep settling from rest on z = 0.
struct SettlingBlock {
  std::string frames = "0:2";     ///< the graph's frames
  bool tank = true;               ///< in a 0.4 x 0.2 x 0.3 m box container (a Boundary named tank)
  std::string domain_top = "0.4";
  std::string duration = "0.1";   ///< seconds, at 20 frames per second
  std::string surface_params;     ///< the MarchingCubes's params, e.g. "{normals: true}"; none if empty
};

/// `spillway: 1`, the frames, and the nodes water (Emitter), tank (Boundary, if any), sim
/// (SPHSolver), frame (Replay of sim) and surface (MarchingCubes of frame), under `nodes:`.
inline std::string settling_block_graph(const SettlingBlock& b = {}) {
  std::string g = "spillway: 1\nframes: " + b.frames +
                  "\nnodes:\n"
                  "  water:\n"
                  "    type: Emitter\n"
                  "    params: {kind: block, lower: [0, 0, 0], upper: [0.4, 0.2, 0.1]}\n";
  if (b.tank)
    g += "  tank:\n"
         "    type: Boundary\n"
         "    params: {shape: box_container, a: [0, 0, 0], b: [0.4, 0.2, 0.3]}\n";
  g += "  sim:\n"
       "    type: SPHSolver\n"
       "    inputs: {emitters: water.emitters" + std::string(b.tank ? ", boundaries: tank.boundaries" : "") + "}\n"
       "    params: {particle_radius: 0.01, domain_lower: [-0.1, -0.1, -0.1], domain_upper: [0.5, 0.3, " +
       b.domain_top + "],\n"
       "             duration: " + b.duration + ", fps: 20}\n"
       "  frame:\n"
       "    type: Replay\n"
       "    inputs: {frames: sim.frames}\n"
       "  surface:\n"
       "    type: MarchingCubes\n"
       "    inputs: {particles: frame.particles}\n";
  if (!b.surface_params.empty()) g += "    params: " + b.surface_params + "\n";
  return g;
}

}  // namespace spillway::testing
