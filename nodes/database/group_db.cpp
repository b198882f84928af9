// The group_db value type (layout in group_db.hpp).
#include "group_db.hpp"

#include <cmath>
#include <cstdio>
#include <algorithm>
#include <cstdlib>
#include <mutex>
#include <new>
#include <numeric>
#include <span>
#include <stdexcept>

#include <sys/mman.h>

#include "spillway/h5.hpp"
#include "spillway/hash.hpp"

namespace spillway::database {

namespace {

std::string group_name(std::size_t k) {
  char buffer[32];
  std::snprintf(buffer, sizeof buffer, "group_%06zu", k);
  return buffer;
}

void check_group(const Group& g, std::size_t k) {
  const std::size_t n = g.ids.size();
  const std::string which = "group " + std::to_string(k);
  if (n == 0) throw std::invalid_argument(which + " has no particles");
  if (g.alive.size() % n != 0 || g.alive.empty()) throw std::invalid_argument(which + ": alive is not frames x n");
  const std::size_t frames = g.alive.size() / n;
  if (g.trajectory.size() != 3 * frames * n) throw std::invalid_argument(which + ": trajectory is not frames x n x 3");
  if (g.velocity_at_capture.size() != 3 * n) throw std::invalid_argument(which + ": velocity_at_capture is not n x 3");
  if (!g.entry.empty() && g.entry.size() != n) throw std::invalid_argument(which + ": entry is not n");
  if (!g.core.empty() && g.core.size() != n) throw std::invalid_argument(which + ": core is not n");
  if (!g.velocity.empty() && g.velocity.size() != 3 * frames * n) throw std::invalid_argument(which + ": velocity is not frames x n x 3");
  if (!(std::isfinite(g.duration) && g.duration >= 0.0)) throw std::invalid_argument(which + ": duration must be >= 0");
  if (g.capture_frame < g.first_frame || g.capture_frame >= g.first_frame + static_cast<std::int64_t>(frames)) {
    throw std::invalid_argument(which + ": capture_frame outside its trajectory");
  }
}

std::array<double, 3> read3(const h5::Group& group, const char* name) {
  const auto v = group.read<double>(name);
  if (v.size() != 3) throw_load_error("group database", group.where(), std::string("'") + name + "' does not hold 3 numbers");
  return {v[0], v[1], v[2]};
}

/// Each of n particles' first and last row alive in `alive` [rows, n] (Group::born, dies).
// Without a branch per flag (a branch on it was mispredicted about as often as not: a frame of the river
// read alone spent most of its FrameAssembly time here), so that the compiler vectorises the row: an
// alive flag masks the row number into the minimum (born) and the maximum (dies).
void derive_lifetimes(const std::uint8_t* alive, std::size_t n, std::size_t rows, Group& g) {
  g.born.assign(n, static_cast<std::uint32_t>(rows));
  g.dies.assign(n, 0);
  std::uint32_t* born = g.born.data();
  std::uint32_t* dies = g.dies.data();
  for (std::size_t r = 0; r < rows; ++r) {
    const auto row = static_cast<std::uint32_t>(r), none = static_cast<std::uint32_t>(rows);
    const std::uint8_t* flags = alive + r * n;
    for (std::size_t i = 0; i < n; ++i) {
      const std::uint32_t mask = 0u - static_cast<std::uint32_t>(flags[i] != 0);
      born[i] = std::min(born[i], (row & mask) | (none & ~mask));
      dies[i] = std::max(dies[i], row & mask);
    }
  }
}

/// Reads a schema-3 group's born and dies into `g`, refused unless each is a row of its `rows` (or the pair
/// born = rows, dies = 0 of a particle never alive): the frames index rows with them unchecked.
void read_lifetimes(const h5::Group& in, std::size_t n, std::size_t rows, Group& g) {
  const std::vector<std::int32_t> born = in.read<std::int32_t>("born"), dies = in.read<std::int32_t>("dies");
  if (born.size() != n || dies.size() != n) throw std::runtime_error("its born or dies is not n");
  g.born.resize(n);
  g.dies.resize(n);
  const auto last = static_cast<std::int64_t>(rows) - 1;
  for (std::size_t i = 0; i < n; ++i) {
    const bool never = born[i] == static_cast<std::int64_t>(rows) && dies[i] == 0;
    if (!never && !(born[i] >= 0 && born[i] <= dies[i] && dies[i] <= last)) {
      throw std::runtime_error("particle " + std::to_string(i) + "'s born and dies (" + std::to_string(born[i]) + ", " +
                               std::to_string(dies[i]) + ") are not rows 0.." + std::to_string(last));
    }
    g.born[i] = static_cast<std::uint32_t>(born[i]);
    g.dies[i] = static_cast<std::uint32_t>(dies[i]);
  }
}

/// Empty when row r of alive flags agrees with born and dies (no particle alive outside them), else why not.
std::optional<std::string> disagreement(const std::uint8_t* alive, std::size_t r, const Group& g) {
  for (std::size_t i = 0; i < g.born.size(); ++i) {
    if (alive[i] != 0 && (g.born[i] > r || g.dies[i] < r)) {
      return "its alive row " + std::to_string(r) + " disagrees with born and dies at particle " + std::to_string(i);
    }
  }
  return std::nullopt;
}

/// The bytes an outline reads of the file.
std::size_t outline_bytes(const GroupInfo& info) {
  const std::size_t n = info.particles;
  return 8 * n + (info.has_entry ? 4 * n : 0) + (info.has_lifetimes ? 8 * n : info.frames * n);
}

GroupInfo info_of(const Group& g) {
  GroupInfo info;
  info.capture_frame = g.capture_frame;
  info.first_frame = g.first_frame;
  info.particles = g.size();
  info.frames = g.frames();
  info.duration = g.duration;
  info.has_entry = g.has_entry();
  info.has_core = !g.core.empty();
  info.has_velocity = g.has_velocity();
  return info;
}

std::size_t elements(const std::vector<std::size_t>& shape) {
  std::size_t n = 1;
  for (std::size_t d : shape) n *= d;
  return n;
}

/// The first non-finite number of `values`, described, if any.
std::optional<std::string> non_finite(std::span<const float> values, const char* what) {
  for (float v : values)
    if (!std::isfinite(v)) return std::string("has a non-finite ") + what;
  return std::nullopt;
}

/// Rows read together by the per-frame path: a frame reads two rows of each emission, and the next
/// frames the rows after them. Measured on the river (frame 10^6 alone, 77 emissions): one row per
/// read is the fastest, since copying data costs more here than HDF5's ~30 us per call; 2, 4 and 8
/// rows per read read 1.5, 2.4 and 4.4 times the rows' bytes.
constexpr std::size_t kRowsPerBlock = 1;

/// Memory for what the per-frame path reads, in chunks advised to use 2 MiB pages (a hint; without
/// transparent huge pages nothing changes). Filling fresh 4 KiB pages costs a page fault each, and
/// on a virtual machine 16 MB of them cost more than reading the data; 2 MiB pages cost 1/512 of
/// the faults. Never freed before the database: the rows read stay for the next frames.
class RowArena {
 public:
  template <class T>
  T* take(std::size_t count) {
    const std::size_t bytes = (count * sizeof(T) + 63) & ~std::size_t{63};
    std::lock_guard lock(mutex_);
    if (bytes > left_) {
      constexpr std::size_t kHuge = std::size_t{2} << 20;
      const std::size_t size = std::max<std::size_t>(8 * kHuge, (bytes + kHuge - 1) & ~(kHuge - 1));
      void* chunk = std::aligned_alloc(kHuge, size);
      if (chunk == nullptr) throw std::bad_alloc();
      chunks_.emplace_back(static_cast<std::byte*>(chunk));
      (void)::madvise(chunk, size, MADV_HUGEPAGE);
      next_ = static_cast<std::byte*>(chunk);
      left_ = size;
    }
    T* out = reinterpret_cast<T*>(next_);
    next_ += bytes;
    left_ -= bytes;
    return out;
  }

 private:
  struct Free {
    void operator()(std::byte* p) const { std::free(p); }
  };
  std::mutex mutex_;
  std::vector<std::unique_ptr<std::byte, Free>> chunks_;
  std::byte* next_ = nullptr;
  std::size_t left_ = 0;
};

}  // namespace

std::size_t GroupInfo::bytes() const {
  const std::size_t n = particles, cells = frames * particles;
  return n * 8 + cells * 3 * 4 + cells + n * 3 * 4 + (has_entry ? n * 4 : 0) + (has_core ? n : 0) +
         (has_velocity ? cells * 3 * 4 : 0);
}

/// What a lazily loaded database has read of its file. Each group (the layer last) has a stage,
/// and its trajectory and velocity rows in blocks of kRowsPerBlock, each read once; a mutex per
/// group serialises its reads (HDF5 itself takes its own lock inside every call, h5.cpp).
struct GroupDB::Lazy {
  enum Stage : int { kNothing = 0, kOutline = 1, kWhole = 2 };
  struct Block {
    std::atomic<bool> ready{false};
    float* trajectory = nullptr;  ///< in `arena`, taken on the first try (a failed read retries into it)
    float* velocity = nullptr;
  };
  struct Slot {
    std::string name;  ///< "group_000012" or "layer"
    std::mutex mutex;
    std::atomic<int> stage{kNothing};
    std::uint8_t* alive = nullptr;  ///< the whole of it, in `arena`, read with the outline (schema 2)
    /// Schema 3: alive row by row, each in `arena` once read (null before); made with the outline.
    std::unique_ptr<std::atomic<std::uint8_t*>[]> alive_rows;
    std::unique_ptr<Block[]> blocks;  ///< made with the outline, once the frame count is checked
    /// Where trajectory and velocity lie in the file, found with the outline, when read_span may read
    /// them with pread (contiguous, unfiltered float32; h5::Group::raw_extent); empty otherwise.
    std::optional<h5::RawExtent> raw_trajectory, raw_velocity, raw_alive;
  };
  h5::Group file;  ///< the value's group, opened again: it keeps the file open while the value lives
  std::optional<h5::RawFile> raw;  ///< the same file for pread (empty when HDF5 reads it another way)
  std::int64_t version = 0;
  std::unique_ptr<Slot[]> slots;
  RowArena arena;
  std::atomic<std::size_t> bytes_read{0}, bytes_read_raw{0};

  /// An error naming the file and slot `s`'s group for a read of it that failed with `why`.
  [[noreturn]] void refuse(const Slot& s, const std::string& why) const {
    throw_load_error("group database", file.where(),
                     "cannot read '" + s.name + "' (" + why + "); the file is damaged or changed since it was opened");
  }

  /// Runs a read of slot `s`'s group; any failure becomes an error naming the file and the group.
  template <class F>
  void read(const Slot& s, F&& f) const {
    try {
      f(file.open_group(s.name));
    } catch (const std::exception& e) {
      refuse(s, e.what());
    }
  }
};

GroupDB::GroupDB(std::array<double, 3> origin, std::array<double, 3> box_lower, std::array<double, 3> box_upper,
                 double fps, std::string source, std::vector<Group> groups, OverlapInfo overlap,
                 std::optional<Group> layer)
    : origin_(origin), box_lower_(box_lower), box_upper_(box_upper), fps_(fps), source_(std::move(source)),
      groups_(std::move(groups)), overlap_(overlap), layer_(std::move(layer)) {
  if (!(std::isfinite(fps_) && fps_ > 0.0)) throw std::invalid_argument("group database: fps must be positive");
  if (layer_ && layer_->ids.empty()) layer_.reset();
  std::vector<Group*> all;
  for (Group& g : groups_) all.push_back(&g);
  if (layer_) all.push_back(&*layer_);
  for (std::size_t k = 0; k < all.size(); ++k) {
    Group& g = *all[k];
    check_group(g, k);
    derive_lifetimes(g.alive.data(), g.size(), g.frames(), g);
    infos_.push_back(info_of(g));
  }
}

// The lazy form: groups_ and layer_ hold each group's metadata only, until it is read.
GroupDB::GroupDB(std::array<double, 3> origin, std::array<double, 3> box_lower, std::array<double, 3> box_upper,
                 double fps, std::string source, OverlapInfo overlap, std::vector<GroupInfo> infos,
                 std::unique_ptr<Lazy> lazy)
    : origin_(origin), box_lower_(box_lower), box_upper_(box_upper), fps_(fps), source_(std::move(source)),
      overlap_(overlap), infos_(std::move(infos)), lazy_(std::move(lazy)) {
  if (!(std::isfinite(fps_) && fps_ > 0.0)) throw std::invalid_argument("group database: fps must be positive");
  const bool layer = lazy_->slots[infos_.size() - 1].name == "layer";
  groups_.resize(infos_.size() - (layer ? 1 : 0));
  if (layer) layer_.emplace();
  for (std::size_t j = 0; j < infos_.size(); ++j) {
    Group& g = j < groups_.size() ? groups_[j] : *layer_;
    g.capture_frame = infos_[j].capture_frame;
    g.first_frame = infos_[j].first_frame;
    g.duration = infos_[j].duration;
  }
}

GroupDB::~GroupDB() = default;

std::size_t GroupDB::bytes() const {
  std::size_t total = sizeof(*this) + source_.size();
  for (const GroupInfo& info : infos_) total += info.bytes();
  return total;
}

std::size_t GroupDB::bytes_read() const {
  return lazy_ ? lazy_->bytes_read.load() : 0;
}

std::size_t GroupDB::bytes_read_raw() const {
  return lazy_ ? lazy_->bytes_read_raw.load() : 0;
}

std::size_t GroupDB::slot_index(std::size_t k) const {
  if (k == kLayer && layer_) return groups_.size();
  if (k >= groups_.size()) {
    throw std::out_of_range("group database: no group " + (k == kLayer ? std::string("'layer'") : std::to_string(k)) +
                            " (it holds " + std::to_string(groups_.size()) + ")");
  }
  return k;
}

Group& GroupDB::slot_group(std::size_t k) const {
  return k == kLayer ? *layer_ : groups_[k];
}

const GroupInfo& GroupDB::info(std::size_t k) const {
  return infos_[slot_index(k)];
}

const std::vector<Group>& GroupDB::groups() const {
  read_all();
  return groups_;
}

const Group& GroupDB::group(std::size_t k) const {
  slot_index(k);
  read_whole(k);
  return slot_group(k);
}

const Group* GroupDB::layer() const {
  if (!layer_) return nullptr;
  read_whole(kLayer);
  return &*layer_;
}

const Group& GroupDB::outline(std::size_t k) const {
  slot_index(k);
  read_outline(k);
  return slot_group(k);
}

void GroupDB::read_all() const {
  if (!lazy_) return;
  for (std::size_t k = 0; k < groups_.size(); ++k) read_whole(k);
  if (layer_) read_whole(kLayer);
}

void GroupDB::read_outline(std::size_t k) const {
  if (!lazy_) return;
  Lazy::Slot& s = lazy_->slots[slot_index(k)];
  if (s.stage.load(std::memory_order_acquire) >= Lazy::kOutline) return;
  std::lock_guard lock(s.mutex);
  if (s.stage.load(std::memory_order_relaxed) >= Lazy::kOutline) return;
  const GroupInfo& info = infos_[slot_index(k)];
  const std::size_t n = info.particles;
  Group& g = slot_group(k);
  lazy_->read(s, [&](const h5::Group& in) {
    // Read into a copy and moved in whole: a failed read leaves the group as it was, to fail again.
    // The per-frame path needs only these; core and velocity_at_capture come with the whole group.
    Group read;
    // The sizes the file declares are checked against the data it holds before anything is sized by
    // them (a damaged or hostile file may declare terabytes): n by reading ids, alive's frames x n by
    // reading one row of it (read_rows checks the whole dataset first), and only then its buffer.
    read.ids = in.read<std::uint64_t>("ids");
    if (info.has_entry) read.entry = in.read<float>("entry");
    if (read.ids.size() != n || read.entry.size() != (info.has_entry ? n : 0)) {
      throw std::runtime_error("its arrays are not the sizes the file declared when it was opened");
    }
    std::vector<std::uint8_t> last_row(n);
    in.read_rows<std::uint8_t>("alive", info.frames - 1, 1, last_row);
    if (info.has_lifetimes) {  // stored: alive is read row by row as frames show them (alive_row)
      read_lifetimes(in, n, info.frames, read);
      if (auto bad = disagreement(last_row.data(), info.frames - 1, read)) throw std::runtime_error(*bad);
      if (!s.alive_rows) s.alive_rows = std::make_unique<std::atomic<std::uint8_t*>[]>(info.frames);
    } else {
      if (s.alive == nullptr) s.alive = lazy_->arena.take<std::uint8_t>(info.frames * n);
      in.read_into<std::uint8_t>("alive", std::span<std::uint8_t>(s.alive, info.frames * n));
      derive_lifetimes(s.alive, n, info.frames, read);
    }
    if (!s.blocks) s.blocks = std::make_unique<Lazy::Block[]>((info.frames + kRowsPerBlock - 1) / kRowsPerBlock);
    if (lazy_->raw) {  // where rows may be read straight from the file (checked against n and frames)
      const std::vector<std::size_t> shape{info.frames, n, 3}, flags{info.frames, n};
      s.raw_trajectory = in.raw_extent<float>("trajectory");
      if (info.has_velocity) s.raw_velocity = in.raw_extent<float>("velocity");
      if (info.has_lifetimes) s.raw_alive = in.raw_extent<std::uint8_t>("alive");
      if ((s.raw_trajectory && s.raw_trajectory->dims != shape) || (s.raw_velocity && s.raw_velocity->dims != shape) ||
          (s.raw_alive && s.raw_alive->dims != flags)) {
        throw std::runtime_error("its arrays are not the sizes the file declared when it was opened");
      }
    }
    g.ids = std::move(read.ids);
    g.entry = std::move(read.entry);
    g.born = std::move(read.born);
    g.dies = std::move(read.dies);
  });
  lazy_->bytes_read += outline_bytes(info);
  s.stage.store(Lazy::kOutline, std::memory_order_release);
}

void GroupDB::read_whole(std::size_t k) const {
  if (!lazy_) return;
  Lazy::Slot& s = lazy_->slots[slot_index(k)];
  if (s.stage.load(std::memory_order_acquire) >= Lazy::kWhole) return;
  read_outline(k);
  std::lock_guard lock(s.mutex);
  if (s.stage.load(std::memory_order_relaxed) >= Lazy::kWhole) return;
  const GroupInfo& info = infos_[slot_index(k)];
  Group& g = slot_group(k);
  lazy_->read(s, [&](const h5::Group& in) {
    const std::size_t n = info.particles, cells = info.frames * n;
    std::vector<float> velocity_at_capture = in.read<float>("velocity_at_capture");
    std::vector<std::uint8_t> core;
    if (info.has_core) core = in.read<std::uint8_t>("core");
    std::vector<float> trajectory = in.read<float>("trajectory"), velocity;
    if (info.has_velocity) velocity = in.read<float>("velocity");
    if (velocity_at_capture.size() != 3 * n || core.size() != (info.has_core ? n : 0) ||
        trajectory.size() != 3 * cells || velocity.size() != (info.has_velocity ? 3 * cells : 0)) {
      throw std::runtime_error("its arrays are not the sizes the file declared when it was opened");
    }
    if (auto bad = non_finite(trajectory, "trajectory position")) throw std::runtime_error(*bad);
    if (auto bad = non_finite(velocity, "velocity")) throw std::runtime_error(*bad);
    std::vector<std::uint8_t> alive;
    if (info.has_lifetimes) {  // read now, and checked against the stored born and dies
      alive = in.read<std::uint8_t>("alive");
      Group derived;
      if (alive.size() == cells) derive_lifetimes(alive.data(), n, info.frames, derived);
      if (alive.size() != cells) throw std::runtime_error("its arrays are not the sizes the file declared when it was opened");
      if (derived.born != g.born || derived.dies != g.dies) throw std::runtime_error("its born and dies disagree with alive");
    } else {
      alive.assign(s.alive, s.alive + cells);  // the outline's, read already
    }
    g.velocity_at_capture = std::move(velocity_at_capture);
    g.core = std::move(core);
    g.trajectory = std::move(trajectory);
    g.velocity = std::move(velocity);
    g.alive = std::move(alive);
  });
  lazy_->bytes_read += info.bytes() + (info.has_lifetimes ? 8 * info.particles : 0) - outline_bytes(info);
  s.stage.store(Lazy::kWhole, std::memory_order_release);
}

GroupRow GroupDB::row(std::size_t k, std::size_t r) const {
  const std::size_t j = slot_index(k);
  const GroupInfo& info = infos_[j];
  if (r >= info.frames) {
    throw std::out_of_range("group database: row " + std::to_string(r) + " of a group of " +
                            std::to_string(info.frames) + " rows");
  }
  const std::size_t n = info.particles, width = 3 * n;
  const Group& g = slot_group(k);
  if (!lazy_) {
    return {g.trajectory.data() + r * width, info.has_velocity ? g.velocity.data() + r * width : nullptr,
            g.alive.data() + r * n};
  }
  const std::uint8_t* alive = alive_row(k, r);  // first: its outline checks the particle count before blocks are sized by it
  Lazy::Slot& s = lazy_->slots[j];
  if (s.stage.load(std::memory_order_acquire) >= Lazy::kWhole) {
    return {g.trajectory.data() + r * width, info.has_velocity ? g.velocity.data() + r * width : nullptr, alive};
  }
  Lazy::Block& b = s.blocks[r / kRowsPerBlock];
  const std::size_t first = r - r % kRowsPerBlock;
  if (!b.ready.load(std::memory_order_acquire)) {
    std::lock_guard lock(s.mutex);
    if (!b.ready.load(std::memory_order_relaxed)) {
      const std::size_t count = std::min(kRowsPerBlock, info.frames - first);
      if (b.trajectory == nullptr) {
        b.trajectory = lazy_->arena.take<float>(count * width);
        if (info.has_velocity) b.velocity = lazy_->arena.take<float>(count * width);
      }
      lazy_->read(s, [&](const h5::Group& in) {
        const std::span<float> trajectory(b.trajectory, count * width);
        const std::span<float> velocity(b.velocity, info.has_velocity ? count * width : 0);
        in.read_rows<float>("trajectory", first, count, trajectory);
        if (info.has_velocity) in.read_rows<float>("velocity", first, count, velocity);
        if (auto bad = non_finite(trajectory, "trajectory position")) throw std::runtime_error(*bad);
        if (auto bad = non_finite(velocity, "velocity")) throw std::runtime_error(*bad);
      });
      lazy_->bytes_read += count * width * 4 * (info.has_velocity ? 2 : 1);
      b.ready.store(true, std::memory_order_release);
    }
  }
  const std::size_t at = (r - first) * width;
  return {b.trajectory + at, info.has_velocity ? b.velocity + at : nullptr, alive};
}

const std::uint8_t* GroupDB::alive_row(std::size_t k, std::size_t r) const {
  const std::size_t j = slot_index(k);
  const GroupInfo& info = infos_[j];
  if (r >= info.frames) {
    throw std::out_of_range("group database: row " + std::to_string(r) + " of a group of " +
                            std::to_string(info.frames) + " rows");
  }
  if (!lazy_) return slot_group(k).alive.data() + r * info.particles;
  read_outline(k);
  const Lazy::Slot& s = lazy_->slots[j];
  if (!s.alive_rows) return s.alive + r * info.particles;
  if (const std::uint8_t* at = s.alive_rows[r].load(std::memory_order_acquire)) return at;
  return read_alive_row(k, r);
}

// Row r of a schema-3 group's alive flags, read once (pread where the dataset allows, else through HDF5)
// and checked against its born and dies: the frames take a particle's rows from those.
const std::uint8_t* GroupDB::read_alive_row(std::size_t k, std::size_t r) const {
  Lazy::Slot& s = lazy_->slots[slot_index(k)];
  const std::size_t n = info(k).particles;
  std::lock_guard lock(s.mutex);
  if (std::uint8_t* at = s.alive_rows[r].load(std::memory_order_relaxed)) return at;
  std::uint8_t* at = lazy_->arena.take<std::uint8_t>(n);
  if (s.raw_alive) {
    try {
      lazy_->raw->read(s.raw_alive->offset + std::uint64_t{r} * n, at, n);
    } catch (const std::exception& e) {
      lazy_->refuse(s, e.what());
    }
  } else {
    lazy_->read(s, [&](const h5::Group& in) { in.read_rows<std::uint8_t>("alive", r, 1, std::span<std::uint8_t>(at, n)); });
  }
  if (auto bad = disagreement(at, r, slot_group(k))) lazy_->refuse(s, *bad);
  lazy_->bytes_read += n;
  s.alive_rows[r].store(at, std::memory_order_release);
  return at;
}

void GroupDB::read_span(std::size_t k, std::size_t r, std::size_t first, std::size_t count, float* trajectory,
                        float* velocity) const {
  const std::size_t j = slot_index(k);
  const GroupInfo& info = infos_[j];
  if (r >= info.frames || first > info.particles || count > info.particles - first) {
    throw std::out_of_range("group database: particles " + std::to_string(first) + ".." +
                            std::to_string(first + count) +
                            " of row " + std::to_string(r) + " of a group of " + std::to_string(info.frames) + " x " +
                            std::to_string(info.particles));
  }
  if (lazy_) read_outline(k);  // first: it finds where the rows lie, and checks the file's sizes
  const Lazy::Slot* s = lazy_ ? &lazy_->slots[j] : nullptr;
  const bool raw = s && s->stage.load(std::memory_order_acquire) < Lazy::kWhole && s->raw_trajectory &&
                   (!info.has_velocity || s->raw_velocity);
  if (!raw) {  // in memory already, or a dataset HDF5 must decode (chunked, compressed): row() reads it
    const GroupRow row = this->row(k, r);
    std::copy_n(row.trajectory + 3 * first, 3 * count, trajectory);
    if (info.has_velocity) std::copy_n(row.velocity + 3 * first, 3 * count, velocity);
    return;
  }
  const std::uint64_t at = std::uint64_t{12} * (r * info.particles + first);  // bytes into each dataset
  try {
    lazy_->raw->read(s->raw_trajectory->offset + at, trajectory, 12 * count);
    if (info.has_velocity) lazy_->raw->read(s->raw_velocity->offset + at, velocity, 12 * count);
  } catch (const std::exception& e) {
    lazy_->refuse(*s, e.what());
  }
  if (auto bad = non_finite(std::span<const float>(trajectory, 3 * count), "trajectory position")) {
    lazy_->refuse(*s, *bad);
  }
  if (info.has_velocity) {
    if (auto bad = non_finite(std::span<const float>(velocity, 3 * count), "velocity")) lazy_->refuse(*s, *bad);
  }
  const std::size_t bytes = 12 * count * (info.has_velocity ? 2 : 1);
  lazy_->bytes_read += bytes;
  lazy_->bytes_read_raw += bytes;
}

namespace {
/// Units in the spirit of openPMD, as the particle files carry them (docs/formats.md): `unit`,
/// `unitSI` (the factor to SI; 1 here, or none for frames) and a description.
void describe(h5::Group& group, const std::string& dataset, const char* unit, const char* description) {
  group.set_dataset_attr(dataset, "unit", unit);
  if (std::string(unit) != "frames") group.set_dataset_attr(dataset, "unitSI", 1.0);
  group.set_dataset_attr(dataset, "description", description);
}
}  // namespace

void GroupDB::save_fields(h5::Group& group) const {
  read_all();
  group.set_attr("schema_version", kGroupDbSchemaVersion);
  group.set_attr("fps", fps_);
  group.set_attr("source", source_);
  group.write("origin", std::span<const double>(origin_));
  group.write("box_lower", std::span<const double>(box_lower_));
  group.write("box_upper", std::span<const double>(box_upper_));
  describe(group, "origin", "m", "the database's origin: trajectories are float offsets from it");
  describe(group, "box_lower", "m", "the capture box's lower corner (absolute)");
  describe(group, "box_upper", "m", "the capture box's upper corner (absolute)");
  group.set_attr("groups", static_cast<std::int64_t>(groups_.size()));
  group.set_attr("overlap_frames", overlap_.overlap_frames);
  group.set_attr("margin_frames", overlap_.margin_frames);
  group.set_attr("capture_start", overlap_.capture_start);
  group.set_attr("source_last_frame", overlap_.source_last_frame);
  for (std::size_t k = 0; k < groups_.size(); ++k) {
    h5::Group out = group.create_group(group_name(k));
    save_group(out, groups_[k]);
  }
  if (layer_) {
    h5::Group out = group.create_group("layer");
    save_group(out, *layer_);
  }
}

void GroupDB::save_group(h5::Group& out, const Group& g) {
    out.set_attr("capture_frame", g.capture_frame);
    out.set_attr("first_frame", g.first_frame);
    const std::size_t n = g.size(), frames = g.frames();
    out.write("ids", std::span<const std::uint64_t>(g.ids));
    out.write("trajectory", std::span<const float>(g.trajectory), {frames, n, 3});
    out.write("alive", std::span<const std::uint8_t>(g.alive), {frames, n});
    out.write("velocity_at_capture", std::span<const float>(g.velocity_at_capture), {n, 3});
    out.set_attr("duration", g.duration);
    if (g.has_entry()) out.write("entry", std::span<const float>(g.entry));
    if (!g.core.empty()) out.write("core", std::span<const std::uint8_t>(g.core));
    if (g.has_velocity()) out.write("velocity", std::span<const float>(g.velocity), {frames, n, 3});
    const std::vector<std::int32_t> born(g.born.begin(), g.born.end()), dies(g.dies.begin(), g.dies.end());
    out.write("born", std::span<const std::int32_t>(born));
    out.write("dies", std::span<const std::int32_t>(dies));
    describe(out, "ids", "1", "the particles' ids in the source simulation");
    describe(out, "trajectory", "m", "positions [frame, particle, xyz], offsets from the database's origin");
    out.set_dataset_attr("trajectory", "offset_from", "origin");
    describe(out, "alive", "1", "1 where the particle is in the scene at that frame");
    describe(out, "velocity_at_capture", "m/s", "each particle's velocity at the group's capture");
    if (g.has_entry()) describe(out, "entry", "frames", "when each particle entered the capture box, frames from the group's centre");
    if (!g.core.empty()) describe(out, "core", "1", "1 for the group's own water (its interval), 0 for its margins");
    if (g.has_velocity()) describe(out, "velocity", "m/s", "velocities [frame, particle, xyz]");
    describe(out, "born", "1", "each particle's first row alive (frames if never)");
    describe(out, "dies", "1", "each particle's last row alive (0 if never)");
}

// The same content hashes the same read eagerly or lazily; hashing reads every group (only tests and
// writers' manifests hash a value, never the per-frame path).
void GroupDB::hash_fields(Hasher& hasher) const {
  read_all();
  // 2, not the schema: schema 3 added only what is derived from alive (born, dies, not hashed), so a
  // database hashes as it did, and entries stamped before stay verified.
  hasher.u64(std::uint64_t{2}).f64(fps_).str(source_);
  for (double v : origin_) hasher.f64(v);
  for (double v : box_lower_) hasher.f64(v);
  for (double v : box_upper_) hasher.f64(v);
  hasher.u64(groups_.size()).f64(overlap_.overlap_frames).f64(overlap_.margin_frames).i64(overlap_.capture_start);
  hasher.i64(overlap_.source_last_frame);
  std::vector<const Group*> all;
  for (const Group& g : groups_) all.push_back(&g);
  if (layer_) all.push_back(&*layer_);
  hasher.u64(layer_ ? 1 : 0);
  for (const Group* gp : all) {
    const Group& g = *gp;
    hasher.f64(g.duration).f32s(g.entry).f32s(g.velocity).u64(g.core.size());
    hasher.bytes(g.core.data(), g.core.size());
    hasher.i64(g.capture_frame).i64(g.first_frame);
    hasher.u64s(g.ids);
    hasher.f32s(g.trajectory);
    hasher.f32s(g.velocity_at_capture);
    hasher.u64(g.alive.size());
    hasher.bytes(g.alive.data(), g.alive.size());
  }
}

std::optional<std::string> GroupDB::find_non_finite() const {
  // A lazily loaded database checks each array as it reads it (a non-finite one is an error naming the
  // file then): nothing is read here, so that the GroupDB node's output check does not read it all.
  if (lazy_) return std::nullopt;
  for (std::size_t k = 0; k < groups_.size(); ++k) {
    for (float v : groups_[k].trajectory) {
      if (!std::isfinite(v)) return "group " + std::to_string(k) + " has a non-finite trajectory position";
    }
    for (float v : groups_[k].velocity) {
      if (!std::isfinite(v)) return "group " + std::to_string(k) + " has a non-finite velocity";
    }
  }
  if (layer_) {
    for (float v : layer_->trajectory)
      if (!std::isfinite(v)) return std::string("the standing water has a non-finite position");
  }
  return std::nullopt;
}

std::string GroupDB::summary() const {
  std::size_t particles = 0;
  for (std::size_t k = 0; k < groups_.size(); ++k) particles += infos_[k].particles;
  return "group_db " + std::to_string(groups_.size()) + " groups, " + std::to_string(particles) + " particles" +
         (layer_ ? ", standing water " + std::to_string(info(kLayer).particles) : std::string());
}

bool GroupDB::has_entry_times() const {
  if (groups_.empty()) return false;
  for (std::size_t k = 0; k < groups_.size(); ++k)
    if (!infos_[k].has_entry) return false;
  return true;
}

double GroupDB::mean_capture_interval() const {
  double sum = 0.0;
  bool durations = !groups_.empty();
  for (std::size_t k = 0; k < groups_.size(); ++k) {
    durations = durations && infos_[k].duration > 0.0;
    sum += infos_[k].duration;
  }
  if (durations) return sum / static_cast<double>(groups_.size());
  if (groups_.size() < 2) return 0.0;
  return static_cast<double>(groups_.back().capture_frame - groups_.front().capture_frame) /
         static_cast<double>(groups_.size() - 1);
}

// A group's sizes come from the shapes of ids (n) and trajectory (frames); every other array is checked
// against them when it is read (read_outline, read_whole, read_span: each refuses an array of another size
// by the file's and the group's names), so that loading opens two datasets a group, not ten (a frame of the
// river alone spent a fifth of its time here).
GroupInfo GroupDB::read_info(const h5::Group& in, std::int64_t version) {
  GroupInfo info;
  info.capture_frame = in.attr_int("capture_frame");
  info.first_frame = in.attr_int("first_frame");
  const std::size_t n = elements(in.shape("ids"));
  const auto shape = in.shape("trajectory");
  const auto refuse = [&](const std::string& why) { throw_load_error("group database", in.where(), why); };
  if (shape.size() != 3 || shape[1] != n || shape[2] != 3) refuse("'trajectory' is not [frames, n, 3]");
  if (!in.has("alive") || !in.has("velocity_at_capture")) refuse("has no 'alive' or 'velocity_at_capture'");
  if (n == 0) refuse("has no particles");
  if (shape[0] == 0) refuse("trajectory has no frames");
  info.particles = n;
  info.frames = shape[0];
  if (version >= 2) {
    info.duration = in.attr_double("duration");
    info.has_entry = in.has("entry");
    info.has_core = in.has("core");
    info.has_velocity = in.has("velocity");
  }
  if (version >= 3) {
    if (!in.has("born") || !in.has("dies")) refuse("has no 'born' or 'dies' (schema 3 stores them)");
    info.has_lifetimes = true;
  }
  if (!(std::isfinite(info.duration) && info.duration >= 0.0)) refuse("duration must be >= 0");
  if (info.capture_frame < info.first_frame || info.capture_frame > info.last_frame()) {
    refuse("capture_frame outside its trajectory");
  }
  return info;
}

ValuePtr GroupDB::load(const h5::Group& group) {
  if (!group.has_attr("type") || group.attr_string("type") != type()) {
    throw_load_error("group database", group.where(), "is not a group database (attribute 'type' is not 'group_db')");
  }
  if (!group.has_attr("schema_version")) throw_load_error("group database", group.where(), "has no 'schema_version'");
  const std::int64_t version = group.attr_int("schema_version");
  if (version < 1 || version > kGroupDbSchemaVersion) {
    throw_load_error("group database", group.where(), "has schema version " + std::to_string(version) + ", this build reads versions 1 to " +
                           std::to_string(kGroupDbSchemaVersion) + "; rebuild the database with this build");
  }
  const std::int64_t count = group.attr_int("groups");
  // The count is checked against the groups the file holds before anything is sized by it.
  if (count < 0 || (count > 0 && !group.has(group_name(static_cast<std::size_t>(count - 1))))) {
    throw_load_error("group database", group.where(), "says it holds " + std::to_string(count) + " groups, but '" +
                           group_name(static_cast<std::size_t>(std::max<std::int64_t>(count - 1, 0))) +
                           "' is missing (truncated, or not written by a Writer)");
  }
  // The last name alone proves little: a 38 KB file holding just 'group_009999999' would have
  // 1e7 groups sized before the first missing one is found. The groups must all be there.
  std::size_t held = 0;
  for (const std::string& child : group.children()) held += child.rfind("group_", 0) == 0 ? 1 : 0;
  if (held != static_cast<std::uint64_t>(count)) {
    throw_load_error("group database", group.where(), "says it holds " + std::to_string(count) + " groups, but " +
                                                          std::to_string(held) + " are in the file (truncated, or not written by a Writer)");
  }
  // The metadata of every group now (attributes and shapes), their arrays when they are first used.
  std::vector<std::string> names;
  std::vector<GroupInfo> infos;
  for (std::size_t k = 0; k < held; ++k) {
    const std::string name = group_name(k);
    if (!group.has(name)) throw_load_error("group database", group.where(), "is missing '" + name + "' (truncated?)");
    infos.push_back(read_info(group.open_group(name), version));
    names.push_back(name);
  }
  // A layer of no particles is none (as the constructor drops one).
  if (version >= 2 && group.has("layer") && elements(group.open_group("layer").shape("ids")) > 0) {
    infos.push_back(read_info(group.open_group("layer"), version));
    names.push_back("layer");
  }
  auto lazy = std::make_unique<Lazy>();
  lazy->file = group.reopen();
  lazy->raw = group.raw_file();
  lazy->version = version;
  lazy->slots = std::make_unique<Lazy::Slot[]>(names.size());
  for (std::size_t j = 0; j < names.size(); ++j) lazy->slots[j].name = names[j];
  OverlapInfo overlap;
  if (version >= 2) {
    overlap.overlap_frames = group.attr_double("overlap_frames");
    overlap.margin_frames = group.attr_double("margin_frames");
    overlap.capture_start = group.attr_int("capture_start");
    if (group.has_attr("source_last_frame")) overlap.source_last_frame = group.attr_int("source_last_frame");
  }
  try {
    if (infos.empty()) {  // nothing to read later
      return std::make_shared<GroupDB>(read3(group, "origin"), read3(group, "box_lower"), read3(group, "box_upper"),
                                       group.attr_double("fps"), group.attr_string("source"), std::vector<Group>{},
                                       overlap);
    }
    return std::shared_ptr<GroupDB>(new GroupDB(read3(group, "origin"), read3(group, "box_lower"),
                                                read3(group, "box_upper"), group.attr_double("fps"),
                                                group.attr_string("source"), overlap, std::move(infos), std::move(lazy)));
  } catch (const std::invalid_argument& e) {
    throw_load_error("group database", group.where(), e.what());
  }
}

SPILLWAY_REGISTER_VALUE_TYPE(GroupDB, "A particle database: captured groups with their trajectories (group_db.hpp).");

}  // namespace spillway::database
