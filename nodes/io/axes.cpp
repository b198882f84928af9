// Z-up to Y-up for the values that have positions (axes.hpp).
#include "axes.hpp"

#include <array>
#include <memory>
#include <span>
#include <stdexcept>
#include <vector>

#include "spillway/mesh.hpp"
#include "spillway/particles.hpp"

namespace spillway::io {

namespace {

// 0 - y rather than -y: a zero stays +0, so an ASCII file never prints "-0".
std::array<double, 3> turned(const std::array<double, 3>& v) {
  return {v[0], v[2], 0.0 - v[1]};
}

std::vector<float> turned(std::span<const float> xyz) {
  std::vector<float> out(xyz.size());
  for (std::size_t i = 0; i + 2 < xyz.size(); i += 3) {
    out[i] = xyz[i];
    out[i + 1] = xyz[i + 2];
    out[i + 2] = 0.0f - xyz[i + 1];
  }
  return out;
}

std::shared_ptr<const Particles> turned(const Particles& p) {
  ParticleFields f;
  f.origin = turned(p.origin());
  f.time = p.time();
  f.ids.assign(p.ids().begin(), p.ids().end());
  f.positions = turned(p.positions());
  f.velocities = turned(p.velocities());
  if (p.has_density()) f.density.emplace(p.density().begin(), p.density().end());
  if (p.has_weight()) f.weight.emplace(p.weight().begin(), p.weight().end());
  return std::make_shared<const Particles>(std::move(f));
}

}  // namespace

bool has_axes(const std::string& type_name) {
  return type_name == Particles::type() || type_name == ParticleFrames::type() || type_name == Mesh::type();
}

ValuePtr to_y_up(const ValuePtr& value) {
  if (const auto* p = dynamic_cast<const Particles*>(value.get())) return turned(*p);
  if (const auto* s = dynamic_cast<const ParticleFrames*>(value.get())) {
    std::vector<ParticleFrames::FramePtr> frames;
    frames.reserve(s->size());
    for (std::size_t k = 0; k < s->size(); ++k) frames.push_back(turned(s->frame(k)));
    return std::make_shared<const ParticleFrames>(s->fps(), s->start_time(), std::move(frames));
  }
  if (const auto* m = dynamic_cast<const Mesh*>(value.get())) {
    const auto triangles = m->triangles();
    return std::make_shared<const Mesh>(turned(m->origin()), turned(m->vertices()),
                                        std::vector<std::uint32_t>(triangles.begin(), triangles.end()),
                                        turned(m->normals()));
  }
  throw std::invalid_argument("a " + value->type_name() + " has no axes to turn");
}

}  // namespace spillway::io
