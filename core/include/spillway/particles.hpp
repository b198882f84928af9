// A particle frame: points with attributes at one instant. No physics here —
// the SPH solver, the group database and the writers give these numbers meaning.
//
// Precision. Positions are stored as float32 offsets from a double-precision
// `origin`, so what limits precision is the extent of the cloud, not its
// distance from the world origin: a float32 offset of magnitude L resolves about
// L * 6e-8 (a 100 m scene: ~6 micrometres), whether the scene sits at 0 or at
// 1e5 m. Storing absolute float32 coordinates instead would quantise a scene at
// 1e5 m to ~8 mm steps. Use absolute_position() (double) to get positions back.
// Velocities are float32 as they are; densities and weights are float32 too.
//
// HDF5 layout (Particles::save), in the value's group:
//   attribute "type"        "particles"
//   attribute "time"        f64, seconds
//   dataset   "origin"      f64 [3]
//   dataset   "ids"         u64 [N]
//   dataset   "positions"   f32 [N,3], offsets from origin, metres
//   dataset   "velocities"  f32 [N,3], metres per second
//   dataset   "density"     f32 [N], kg/m^3   (only when present)
//   dataset   "weight"      f32 [N], in [0,1] (only when present: the cross-fade weight)
// Each dataset also carries string attributes "unit" ("m", "m/s", "kg/m^3", "1") and
// "description" and a f64 "unitSI" (1: SI already), openPMD-style; "positions" carries
// "offset_from" = "origin". Loading reads none of them (files without them load alike).
#pragma once

#include <array>
#include <memory>
#include <cstddef>
#include <cstdint>
#include <optional>
#include <span>
#include <string>
#include <vector>

#include "spillway/value.hpp"

namespace spillway {

/// The columns of a particle frame, moved into Particles (no copy). Positions
/// and velocities are interleaved xyz, N*3 floats; density and weight are
/// either absent or N floats.
struct ParticleFields {
  std::array<double, 3> origin{0.0, 0.0, 0.0};
  double time = 0.0;
  std::vector<std::uint64_t> ids;
  std::vector<float> positions;   ///< N*3 offsets from `origin`
  std::vector<float> velocities;  ///< N*3
  std::optional<std::vector<float>> density;
  std::optional<std::vector<float>> weight;
};

/// An immutable frame of particles. Ids are unique within a frame and stable
/// over a particle's life (the same id in two frames is the same particle).
class Particles final : public TypedValue<Particles> {
 public:
  static constexpr const char* kTypeName = "particles";
  /// Takes the columns by move. Throws std::invalid_argument naming what is
  /// wrong on mismatched sizes or a duplicate id. Non-finite numbers are
  /// accepted here and reported by find_non_finite (the engine rejects them
  /// at node outputs, naming the node).
  explicit Particles(ParticleFields fields);

  std::size_t bytes() const override;
  std::optional<std::string> find_non_finite() const override;
  std::string summary() const override;
  static ValuePtr load(const h5::Group& group);

  std::size_t size() const { return ids_.size(); }
  bool empty() const { return ids_.empty(); }
  const std::array<double, 3>& origin() const { return origin_; }
  double time() const { return time_; }

  std::span<const std::uint64_t> ids() const { return ids_; }
  /// N*3 float offsets from origin(), interleaved xyz.
  std::span<const float> positions() const { return positions_; }
  std::span<const float> velocities() const { return velocities_; }
  bool has_density() const { return density_.has_value(); }
  bool has_weight() const { return weight_.has_value(); }
  /// Empty when absent.
  std::span<const float> density() const {
    return density_ ? std::span<const float>(*density_) : std::span<const float>();
  }
  std::span<const float> weight() const {
    return weight_ ? std::span<const float>(*weight_) : std::span<const float>();
  }

  /// origin + offset of particle i, in double.
  std::array<double, 3> absolute_position(std::size_t i) const {
    return {origin_[0] + static_cast<double>(positions_[3 * i + 0]),
            origin_[1] + static_cast<double>(positions_[3 * i + 1]),
            origin_[2] + static_cast<double>(positions_[3 * i + 2])};
  }
  std::array<float, 3> velocity(std::size_t i) const {
    return {velocities_[3 * i + 0], velocities_[3 * i + 1], velocities_[3 * i + 2]};
  }

 private:
  void save_fields(h5::Group& group) const override;
  void hash_fields(Hasher& hasher) const override;
  std::array<double, 3> origin_;
  double time_;
  std::vector<std::uint64_t> ids_;
  std::vector<float> positions_;
  std::vector<float> velocities_;
  std::optional<std::vector<float>> density_;
  std::optional<std::vector<float>> weight_;
};

/// A sequence of particle frames at a fixed frame rate (a simulation's output):
/// frame k is at time start_time + k / fps. Frames are shared, not copied.
///
/// HDF5 layout (ParticleFrames::save), in the value's group:
///   attribute "type"        "particle_frames"
///   attribute "fps"         f64, frames per second
///   attribute "start_time"  f64, seconds (the time of frame 0)
///   attribute "count"       i64, number of frames
///   groups    "frame_000000", "frame_000001", ...: each a particles group as above
class ParticleFrames final : public TypedValue<ParticleFrames> {
 public:
  static constexpr const char* kTypeName = "particle_frames";
  using FramePtr = std::shared_ptr<const Particles>;
  /// Throws std::invalid_argument on a non-positive or non-finite fps, or a null frame.
  ParticleFrames(double fps, double start_time, std::vector<FramePtr> frames);
  std::size_t bytes() const override;
  std::optional<std::string> find_non_finite() const override;
  std::string summary() const override;
  static ValuePtr load(const h5::Group& group);

  double fps() const { return fps_; }
  double start_time() const { return start_time_; }
  std::size_t size() const { return frames_.size(); }
  const Particles& frame(std::size_t k) const { return *frames_.at(k); }
  const FramePtr& frame_ptr(std::size_t k) const { return frames_.at(k); }
  /// The HDF5 group name of frame k ("frame_000042").
  static std::string group_name(std::size_t k);

 private:
  void save_fields(h5::Group& group) const override;
  void hash_fields(Hasher& hasher) const override;
  double fps_;
  double start_time_;
  std::vector<FramePtr> frames_;
};

/// Builds a frame one particle at a time from absolute (double) positions.
/// The origin is chosen at build() as the centre of the bounding box (rounded
/// to a multiple of 1/1024 m so that it prints cleanly), unless set explicitly.
class ParticlesBuilder {
 public:
  ParticlesBuilder& reserve(std::size_t n);
  ParticlesBuilder& time(double t);
  ParticlesBuilder& origin(const std::array<double, 3>& o);
  /// Adds one particle. Density and weight are either given for every particle or for none.
  ParticlesBuilder& add(std::uint64_t id, const std::array<double, 3>& position, const std::array<double, 3>& velocity,
                        std::optional<float> density = std::nullopt, std::optional<float> weight = std::nullopt);
  /// Throws std::invalid_argument as Particles does, or when density/weight were given for some particles only.
  Particles build() &&;

 private:
  std::optional<std::array<double, 3>> origin_;
  double time_ = 0.0;
  std::vector<std::uint64_t> ids_;
  std::vector<double> positions_;
  std::vector<float> velocities_;
  std::vector<float> density_;
  std::vector<float> weight_;
};

}  // namespace spillway
