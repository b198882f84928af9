// RAII over the HDF5 C API.
//
// Every entry point takes one process-wide recursive mutex. Debian's libhdf5 is
// built thread-safe, but its own lock is coarse too, and holding ours across a
// whole operation (open, read, close) keeps each error stack read coherent with
// the call that produced it. Recursive, because value loaders call back in here
// while holding a Group of their own.
#include "spillway/h5.hpp"

#include <fcntl.h>
#include <hdf5.h>
#include <sys/mman.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cstdlib>
#include <cstring>
#include <limits>
#include <mutex>
#include <type_traits>
#include <utility>

namespace spillway::h5 {

static_assert(std::is_same_v<hid_t, std::int64_t>, "h5.hpp stores hid_t as int64_t, which holds from HDF5 1.10 on");

namespace {

std::recursive_mutex& library_mutex() {
  static std::recursive_mutex mutex;
  return mutex;
}

/// Holds the library lock for one public operation.
class Lock {
 public:
  Lock() : lock_(library_mutex()) {
    // No atexit handler: HDF5 1.10 frees a file whose H5Fclose fails (a full disk) but
    // keeps its id, and its exit handler then closes the freed file and crashes. Every
    // file is closed by its owner (File), so the handler has nothing to do for us anyway.
    // Effective only before the library initialises, which the first Lock precedes.
    static const bool no_atexit = H5dont_atexit() >= 0;
    (void)no_atexit;
    // The automatic error printer is a per-thread setting in a thread-safe
    // build, so each thread that touches HDF5 must turn it off for itself;
    // otherwise TBB workers would spray HDF5 stack traces onto stderr.
    thread_local bool silenced = false;
    if (!silenced) {
      H5Eset_auto2(H5E_DEFAULT, nullptr, nullptr);
      silenced = true;
    }
  }

 private:
  std::scoped_lock<std::recursive_mutex> lock_;
};

/// An I/O failure's message from HDF5's file driver is a dump of the write call ("file write
/// failed: time = ..., errno = 28, error message = 'No space left on device', buf = ...");
/// the user needs the system's reason, so that is what it becomes.
std::string plain_os_error(const std::string& text) {
  const std::string key = "errno = ";
  const std::size_t at = text.find(key);
  if (at == std::string::npos) return text;
  const int code = std::atoi(text.c_str() + at + key.size());
  if (code <= 0) return text;
  const std::size_t colon = text.find(':');
  const std::string what = colon == std::string::npos ? std::string("I/O failed") : text.substr(0, colon);
  return std::string(std::strerror(code)) + " (" + what + ")";
}

/// The most specific message on HDF5's error stack; clears the stack.
std::string take_error_stack() {
  struct Found {
    std::string text;
  } found;
  auto innermost = [](unsigned n, const H5E_error2_t* err, void* data) -> herr_t {
    if (n != 0 || err == nullptr) return 0;
    auto* out = static_cast<Found*>(data);
    try {
      if (err->desc != nullptr && *err->desc != '\0') out->text = err->desc;
      char minor[256] = {};
      if (H5Eget_msg(err->min_num, nullptr, minor, sizeof minor) > 0) {
        out->text += out->text.empty() ? minor : std::string(" (") + minor + ")";
      }
    } catch (...) {
      // Out of memory while describing an error: report what we have.
    }
    return 0;
  };
  H5Ewalk2(H5E_DEFAULT, H5E_WALK_UPWARD, innermost, &found);
  H5Eclear2(H5E_DEFAULT);
  return plain_os_error(found.text);
}

[[noreturn]] void fail(const std::string& what) {
  const std::string detail = take_error_stack();
  throw Error(detail.empty() ? what : what + ": " + detail);
}

/// Owns one HDF5 identifier and closes it with the matching H5?close.
class Handle {
 public:
  using Closer = herr_t (*)(hid_t);
  Handle(hid_t id, Closer closer) : id_(id), closer_(closer) {}
  ~Handle() {
    if (id_ >= 0) closer_(id_);
  }
  Handle(Handle&& other) noexcept : id_(std::exchange(other.id_, -1)), closer_(other.closer_) {}
  Handle(const Handle&) = delete;
  Handle& operator=(const Handle&) = delete;
  Handle& operator=(Handle&&) = delete;
  hid_t get() const { return id_; }
  /// Gives up ownership (to a File, which closes the id itself).
  hid_t release() { return std::exchange(id_, -1); }
  /// Closes now, so that a failing close is reported instead of ignored.
  bool close() {
    const hid_t id = std::exchange(id_, -1);
    return id < 0 || closer_(id) >= 0;
  }

 private:
  hid_t id_;
  Closer closer_;
};

Handle checked(hid_t id, Handle::Closer closer, const std::string& what) {
  if (id < 0) fail(what);
  return Handle(id, closer);
}

std::string join_where(const std::string& base, const std::string& name) {
  if (!base.empty() && base.back() == '/') return base + name;
  return base + "/" + name;
}

/// Memory and file types of the numeric element types. Files are written
/// little-endian explicitly so that they mean the same on any reader.
template <class T>
struct Types;
template <>
struct Types<float> {
  static hid_t memory() { return H5T_NATIVE_FLOAT; }
  static hid_t file() { return H5T_IEEE_F32LE; }
};
template <>
struct Types<double> {
  static hid_t memory() { return H5T_NATIVE_DOUBLE; }
  static hid_t file() { return H5T_IEEE_F64LE; }
};
template <>
struct Types<std::int32_t> {
  static hid_t memory() { return H5T_NATIVE_INT32; }
  static hid_t file() { return H5T_STD_I32LE; }
};
template <>
struct Types<std::int64_t> {
  static hid_t memory() { return H5T_NATIVE_INT64; }
  static hid_t file() { return H5T_STD_I64LE; }
};
template <>
struct Types<std::uint64_t> {
  static hid_t memory() { return H5T_NATIVE_UINT64; }
  static hid_t file() { return H5T_STD_U64LE; }
};
template <>
struct Types<std::uint8_t> {
  static hid_t memory() { return H5T_NATIVE_UINT8; }
  static hid_t file() { return H5T_STD_U8LE; }
};

/// A variable-length UTF-8 string type, the form h5py and most tools read natively.
Handle vlen_utf8_type() {
  Handle type = checked(H5Tcopy(H5T_C_S1), H5Tclose, "cannot create a string type");
  if (H5Tset_size(type.get(), H5T_VARIABLE) < 0 || H5Tset_cset(type.get(), H5T_CSET_UTF8) < 0) {
    fail("cannot create a string type");
  }
  return type;
}

void check_no_nul(const std::string& s, const std::string& where) {
  // HDF5 stores C strings: an embedded NUL would silently cut the value short.
  if (s.find('\0') != std::string::npos) {
    throw std::invalid_argument(where + ": string contains a NUL character, which HDF5 cannot store");
  }
}

/// Reads string data (a dataset or an attribute) whatever its string flavour:
/// our own files hold variable-length strings, but files from other tools often
/// hold fixed-length ones.
template <class ReadFn>
std::vector<std::string> read_string_data(hid_t stored_type, hid_t space, std::size_t count, ReadFn&& read,
                                          const std::string& where) {
  if (H5Tget_class(stored_type) != H5T_STRING) throw Error(where + ": is not string data");
  const H5T_cset_t cset = H5Tget_cset(stored_type);
  const htri_t is_variable = H5Tis_variable_str(stored_type);
  if (is_variable < 0) fail(where + ": cannot inspect string type");

  std::vector<std::string> out;
  out.reserve(count);
  if (count == 0) return out;

  if (is_variable > 0) {
    Handle memory = checked(H5Tcopy(H5T_C_S1), H5Tclose, where + ": cannot create a string type");
    if (H5Tset_size(memory.get(), H5T_VARIABLE) < 0 || H5Tset_cset(memory.get(), cset) < 0) {
      fail(where + ": cannot create a string type");
    }
    std::vector<char*> pointers(count, nullptr);
    if (read(memory.get(), pointers.data()) < 0) fail(where + ": cannot read strings");
    try {
      for (char* p : pointers) out.emplace_back(p != nullptr ? p : "");
    } catch (...) {
      H5Dvlen_reclaim(memory.get(), space, H5P_DEFAULT, pointers.data());
      throw;
    }
    H5Dvlen_reclaim(memory.get(), space, H5P_DEFAULT, pointers.data());
    return out;
  }

  const std::size_t width = H5Tget_size(stored_type);
  if (width == 0) fail(where + ": cannot inspect string type");
  Handle memory = checked(H5Tcopy(stored_type), H5Tclose, where + ": cannot create a string type");
  std::vector<char> buffer(width * count);
  if (read(memory.get(), buffer.data()) < 0) fail(where + ": cannot read strings");
  for (std::size_t i = 0; i < count; ++i) {
    const char* begin = buffer.data() + i * width;
    // Fixed-length strings are NUL- or space-padded, depending on the writer.
    std::size_t length = std::find(begin, begin + width, '\0') - begin;
    if (H5Tget_strpad(stored_type) == H5T_STR_SPACEPAD) {
      while (length > 0 && begin[length - 1] == ' ') --length;
    }
    out.emplace_back(begin, length);
  }
  return out;
}

/// Asks for transparent huge pages on a fresh buffer before it is first touched.
/// Filling 100 MB of new memory takes ~25,000 page faults with 4 KiB pages,
/// which costs more than the read itself; with 2 MiB pages it takes ~50.
/// A hint only: without THP the call fails and nothing changes.
void advise_huge_pages(void* data, std::size_t bytes) {
  constexpr std::uintptr_t kHuge = std::uintptr_t{2} << 20;
  if (bytes < 2 * kHuge) return;
  const auto first = reinterpret_cast<std::uintptr_t>(data);
  const std::uintptr_t begin = (first + kHuge - 1) & ~(kHuge - 1);
  const std::uintptr_t end = (first + bytes) & ~(kHuge - 1);
  if (end > begin) (void)::madvise(reinterpret_cast<void*>(begin), end - begin, MADV_HUGEPAGE);
}

std::size_t element_count(hid_t space, const std::string& where) {
  const hssize_t n = H5Sget_simple_extent_npoints(space);
  if (n < 0) fail(where + ": cannot read the dataspace");
  return static_cast<std::size_t>(n);
}

}  // namespace

// ---- Group

Group::Group(std::int64_t id, std::string where) : id_(id), where_(std::move(where)) {}

Group::Group(Group&& other) noexcept : id_(std::exchange(other.id_, -1)), where_(std::move(other.where_)) {}

Group& Group::operator=(Group&& other) noexcept {
  if (this != &other) {
    if (id_ >= 0) {
      Lock lock;
      H5Gclose(id_);
    }
    id_ = std::exchange(other.id_, -1);
    where_ = std::move(other.where_);
  }
  return *this;
}

Group::~Group() {
  if (id_ >= 0) {
    Lock lock;
    H5Gclose(id_);
  }
}

namespace {

void require_open(std::int64_t id, const std::string& where) {
  if (id < 0) throw Error("HDF5 group " + (where.empty() ? std::string("(none)") : where) + " is not open");
}

/// Link-creation properties that create missing parent groups, so "a/b" works as a name.
Handle intermediate_groups_lcpl(const std::string& where) {
  Handle lcpl = checked(H5Pcreate(H5P_LINK_CREATE), H5Pclose, where + ": cannot create properties");
  if (H5Pset_create_intermediate_group(lcpl.get(), 1) < 0) fail(where + ": cannot set properties");
  return lcpl;
}

/// Creation properties without object timestamps: the same value must give the
/// same bytes (reproducible outputs, byte-for-byte comparisons across runs).
Handle untimed(hid_t property_class, const std::string& where) {
  Handle plist = checked(H5Pcreate(property_class), H5Pclose, where + ": cannot create properties");
  if (H5Pset_obj_track_times(plist.get(), 0) < 0) fail(where + ": cannot set properties");
  return plist;
}

}  // namespace

Group Group::create_group(const std::string& name) {
  Lock lock;
  require_open(id_, where_);
  const std::string target = join_where(where_, name);
  Handle lcpl = intermediate_groups_lcpl(target);
  Handle gcpl = untimed(H5P_GROUP_CREATE, target);
  const hid_t id = H5Gcreate2(id_, name.c_str(), lcpl.get(), gcpl.get(), H5P_DEFAULT);
  if (id < 0) fail("cannot create group " + target);
  return Group(id, target);
}

Group Group::open_group(const std::string& name) const {
  Lock lock;
  require_open(id_, where_);
  const std::string target = join_where(where_, name);
  if (!has(name)) throw Error("no group " + target);
  const hid_t id = H5Gopen2(id_, name.c_str(), H5P_DEFAULT);
  if (id < 0) fail("cannot open group " + target);
  return Group(id, target);
}

bool Group::has(const std::string& name) const {
  Lock lock;
  require_open(id_, where_);
  if (name.empty()) return false;
  // H5Lexists fails, rather than answering no, when a parent in the path is missing.
  std::size_t end = 0;
  while (end != std::string::npos) {
    end = name.find('/', end + 1);
    const std::string prefix = name.substr(0, end);
    const htri_t exists = H5Lexists(id_, prefix.c_str(), H5P_DEFAULT);
    if (exists < 0) fail("cannot look up " + join_where(where_, prefix));
    if (exists == 0) return false;
  }
  return true;
}

std::vector<std::string> Group::children() const {
  Lock lock;
  require_open(id_, where_);
  std::vector<std::string> names;
  auto collect = [](hid_t, const char* name, const H5L_info_t*, void* data) -> herr_t {
    try {
      static_cast<std::vector<std::string>*>(data)->emplace_back(name);
      return 0;
    } catch (...) {
      return -1;  // exceptions must not cross the C library
    }
  };
  if (H5Literate(id_, H5_INDEX_NAME, H5_ITER_INC, nullptr, collect, &names) < 0) {
    fail("cannot list " + where_);
  }
  return names;
}

namespace {

template <class T>
void write_dataset(hid_t group, const std::string& where, const std::string& name, std::span<const T> data,
                   std::vector<std::size_t> shape) {
  const std::string target = join_where(where, name);
  if (shape.empty()) shape.push_back(data.size());
  std::vector<hsize_t> dims(shape.begin(), shape.end());
  std::size_t product = 1;
  for (std::size_t d : shape) {
    if (d != 0 && product > std::numeric_limits<std::size_t>::max() / d) {
      throw std::invalid_argument(target + ": shape overflows");
    }
    product *= d;
  }
  if (product != data.size()) {
    throw std::invalid_argument(target + ": shape holds " + std::to_string(product) + " elements, data has " +
                                std::to_string(data.size()));
  }

  Handle space = checked(H5Screate_simple(static_cast<int>(dims.size()), dims.data(), nullptr), H5Sclose,
                         "cannot create dataspace for " + target);
  Handle dcpl = checked(H5Pcreate(H5P_DATASET_CREATE), H5Pclose, "cannot create properties for " + target);
  // Contiguous so that a read is one plain file read into the caller's buffer;
  // no fill, because the single H5Dwrite below overwrites every element anyway.
  if (H5Pset_layout(dcpl.get(), H5D_CONTIGUOUS) < 0 || H5Pset_fill_time(dcpl.get(), H5D_FILL_TIME_NEVER) < 0 ||
      H5Pset_obj_track_times(dcpl.get(), 0) < 0) {
    fail("cannot set properties for " + target);
  }
  Handle lcpl = intermediate_groups_lcpl(target);
  Handle dataset =
      checked(H5Dcreate2(group, name.c_str(), Types<T>::file(), space.get(), lcpl.get(), dcpl.get(), H5P_DEFAULT),
              H5Dclose, "cannot create dataset " + target);
  if (!data.empty() && H5Dwrite(dataset.get(), Types<T>::memory(), H5S_ALL, H5S_ALL, H5P_DEFAULT, data.data()) < 0) {
    fail("cannot write dataset " + target);
  }
  if (!dataset.close()) fail("cannot write dataset " + target);
}

/// Opens a dataset; returns it with its dataspace and element count.
struct OpenDataset {
  Handle dataset;
  Handle space;
  std::size_t count;
};

OpenDataset open_dataset(hid_t group, const std::string& where, const std::string& name) {
  const std::string target = join_where(where, name);
  Handle dataset = checked(H5Dopen2(group, name.c_str(), H5P_DEFAULT), H5Dclose, "cannot open dataset " + target);
  Handle space = checked(H5Dget_space(dataset.get()), H5Sclose, "cannot read the dataspace of " + target);
  const std::size_t count = element_count(space.get(), target);
  return OpenDataset{std::move(dataset), std::move(space), count};
}

/// Deflate, the strongest filter a stock HDF5 has, shrinks data at most ~1032 times.
constexpr std::uint64_t kMaxCompression = 1100;
/// Declared data this small is read even when the file holds none of it (fill values).
constexpr std::uint64_t kUncheckedBytes = std::uint64_t{1} << 20;

/// Refuses a dataset whose declared size its file cannot hold, before a buffer is sized
/// by it: a damaged or hostile file may declare 4e8 elements in 38 KB, and reading it
/// would reserve gigabytes first. The data stored for it must lie in the file, and
/// account for the declared elements (allowing for compression).
void check_declared_size(const OpenDataset& d, const std::string& target) {
  if (d.count == 0) return;
  Handle type = checked(H5Dget_type(d.dataset.get()), H5Tclose, "cannot read the type of " + target);
  const std::uint64_t width = std::max<std::size_t>(H5Tget_size(type.get()), 1);
  const std::uint64_t count = d.count;
  const bool overflows = count > std::numeric_limits<std::uint64_t>::max() / width;
  const std::uint64_t declared = overflows ? std::numeric_limits<std::uint64_t>::max() : count * width;
  const std::uint64_t stored = H5Dget_storage_size(d.dataset.get());
  hsize_t file_bytes = 0;
  {
    Handle file = checked(H5Iget_file_id(d.dataset.get()), H5Fclose, "cannot find the file of " + target);
    if (H5Fget_filesize(file.get(), &file_bytes) < 0) fail("cannot read the size of the file of " + target);
  }
  const auto damaged = [&](const std::string& why) {
    throw Error(target + ": declares " + std::to_string(count) + " elements (" + std::to_string(declared) +
                " bytes) but " + why + "; the file is damaged or was not written whole");
  };
  if (stored > file_bytes) {
    damaged("claims " + std::to_string(stored) + " bytes of storage in a file of " + std::to_string(file_bytes));
  }
  // No overflow: stored is at most the file's size.
  if (declared > std::max(kUncheckedBytes, stored * kMaxCompression)) {
    damaged(stored == 0 ? std::string("the file holds no data for it")
                        : "the file holds only " + std::to_string(stored) + " bytes of data for it");
  }
}

}  // namespace

void Group::write(const std::string& name, std::span<const float> data, std::vector<std::size_t> shape) {
  Lock lock;
  require_open(id_, where_);
  write_dataset(id_, where_, name, data, std::move(shape));
}
void Group::write(const std::string& name, std::span<const double> data, std::vector<std::size_t> shape) {
  Lock lock;
  require_open(id_, where_);
  write_dataset(id_, where_, name, data, std::move(shape));
}
void Group::write(const std::string& name, std::span<const std::int32_t> data, std::vector<std::size_t> shape) {
  Lock lock;
  require_open(id_, where_);
  write_dataset(id_, where_, name, data, std::move(shape));
}
void Group::write(const std::string& name, std::span<const std::int64_t> data, std::vector<std::size_t> shape) {
  Lock lock;
  require_open(id_, where_);
  write_dataset(id_, where_, name, data, std::move(shape));
}
void Group::write(const std::string& name, std::span<const std::uint64_t> data, std::vector<std::size_t> shape) {
  Lock lock;
  require_open(id_, where_);
  write_dataset(id_, where_, name, data, std::move(shape));
}
void Group::write(const std::string& name, std::span<const std::uint8_t> data, std::vector<std::size_t> shape) {
  Lock lock;
  require_open(id_, where_);
  write_dataset(id_, where_, name, data, std::move(shape));
}

void Group::write_strings(const std::string& name, const std::vector<std::string>& data) {
  Lock lock;
  require_open(id_, where_);
  const std::string target = join_where(where_, name);
  std::vector<const char*> pointers;
  pointers.reserve(data.size());
  for (const std::string& s : data) {
    check_no_nul(s, target);
    pointers.push_back(s.c_str());
  }
  const hsize_t dims[1] = {data.size()};
  Handle space = checked(H5Screate_simple(1, dims, nullptr), H5Sclose, "cannot create dataspace for " + target);
  Handle type = vlen_utf8_type();
  Handle lcpl = intermediate_groups_lcpl(target);
  Handle dcpl = untimed(H5P_DATASET_CREATE, target);
  Handle dataset = checked(H5Dcreate2(id_, name.c_str(), type.get(), space.get(), lcpl.get(), dcpl.get(), H5P_DEFAULT),
                           H5Dclose, "cannot create dataset " + target);
  if (!pointers.empty() && H5Dwrite(dataset.get(), type.get(), H5S_ALL, H5S_ALL, H5P_DEFAULT, pointers.data()) < 0) {
    fail("cannot write dataset " + target);
  }
  if (!dataset.close()) fail("cannot write dataset " + target);
}

namespace {

/// A dataset of an open group, with its declared size checked against its file: every read of a
/// dataset starts here, so a loader that sizes a buffer by what it learns is refused as read() is.
OpenDataset open_checked(hid_t group, const std::string& where, const std::string& name) {
  require_open(group, where);
  OpenDataset d = open_dataset(group, where, name);
  check_declared_size(d, join_where(where, name));
  return d;
}

/// The extent of each of an open dataset's dimensions (none for a scalar).
std::vector<hsize_t> dims_of(const OpenDataset& d, const std::string& target) {
  const int rank = H5Sget_simple_extent_ndims(d.space.get());
  if (rank < 0) fail("cannot read the dataspace of " + target);
  std::vector<hsize_t> dims(static_cast<std::size_t>(rank));
  if (rank > 0 && H5Sget_simple_extent_dims(d.space.get(), dims.data(), nullptr) < 0) {
    fail("cannot read the dataspace of " + target);
  }
  return dims;
}

}  // namespace

std::vector<std::size_t> Group::shape(const std::string& name) const {
  Lock lock;
  const std::string target = join_where(where_, name);
  OpenDataset d = open_checked(id_, where_, name);
  const std::vector<hsize_t> dims = dims_of(d, target);
  return std::vector<std::size_t>(dims.begin(), dims.end());
}

template <class T>
std::vector<T> Group::read(const std::string& name) const {
  Lock lock;
  OpenDataset d = open_checked(id_, where_, name);
  std::vector<T> out;
  out.reserve(d.count);
  advise_huge_pages(out.data(), d.count * sizeof(T));
  out.resize(d.count);
  // One H5Dread straight into the result: for a contiguous dataset of the same
  // type HDF5 reads the file directly into this buffer, with no staging copy.
  if (d.count != 0 && H5Dread(d.dataset.get(), Types<T>::memory(), H5S_ALL, H5S_ALL, H5P_DEFAULT, out.data()) < 0) {
    fail("cannot read dataset " + join_where(where_, name));
  }
  return out;
}

template <class T>
void Group::read_into(const std::string& name, std::span<T> out) const {
  Lock lock;
  const std::string target = join_where(where_, name);
  OpenDataset d = open_checked(id_, where_, name);
  if (d.count != out.size()) {
    throw Error(target + ": dataset has " + std::to_string(d.count) + " elements, the buffer " +
                std::to_string(out.size()));
  }
  if (d.count != 0 && H5Dread(d.dataset.get(), Types<T>::memory(), H5S_ALL, H5S_ALL, H5P_DEFAULT, out.data()) < 0) {
    fail("cannot read dataset " + target);
  }
}

template <class T>
void Group::read_rows(const std::string& name, std::size_t first, std::size_t count, std::span<T> out) const {
  Lock lock;
  const std::string target = join_where(where_, name);
  OpenDataset d = open_checked(id_, where_, name);
  const std::vector<hsize_t> dims = dims_of(d, target);
  if (dims.empty()) throw Error(target + ": has no rows to read (a scalar dataset)");
  if (first > dims[0] || count > dims[0] - first) {
    throw Error(target + ": rows " + std::to_string(first) + ".." + std::to_string(first + count) +
                " asked of a dataset of " + std::to_string(dims[0]) + " rows");
  }
  const std::size_t per_row = dims[0] == 0 ? 0 : d.count / static_cast<std::size_t>(dims[0]);
  if (out.size() != count * per_row) {
    throw Error(target + ": " + std::to_string(count) + " rows hold " + std::to_string(count * per_row) +
                " elements, the buffer " + std::to_string(out.size()));
  }
  if (out.empty()) return;
  std::vector<hsize_t> start(dims.size(), 0), extent = dims;
  start[0] = first;
  extent[0] = count;
  if (H5Sselect_hyperslab(d.space.get(), H5S_SELECT_SET, start.data(), nullptr, extent.data(), nullptr) < 0) {
    fail("cannot select rows of " + target);
  }
  // The memory space of the selection's own shape: HDF5 then copies the rows in one piece.
  Handle memory = checked(H5Screate_simple(static_cast<int>(dims.size()), extent.data(), nullptr), H5Sclose,
                          "cannot create dataspace for " + target);
  if (H5Dread(d.dataset.get(), Types<T>::memory(), memory.get(), d.space.get(), H5P_DEFAULT, out.data()) < 0) {
    fail("cannot read rows of dataset " + target);
  }
}

Group Group::reopen() const {
  Lock lock;
  require_open(id_, where_);
  const hid_t again = H5Gopen2(id_, ".", H5P_DEFAULT);
  if (again < 0) fail("cannot open group " + where_ + " again");
  return Group(again, where_);
}

template <class T>
std::optional<RawExtent> Group::raw_extent(const std::string& name) const {
  Lock lock;
  const std::string target = join_where(where_, name);
  OpenDataset d = open_checked(id_, where_, name);
  Handle dcpl = checked(H5Dget_create_plist(d.dataset.get()), H5Pclose, "cannot read the properties of " + target);
  Handle type = checked(H5Dget_type(d.dataset.get()), H5Tclose, "cannot read the type of " + target);
  // Only bytes that are T's as they lie: no chunks, filters, external files, conversion or byte swap.
  if (H5Pget_layout(dcpl.get()) != H5D_CONTIGUOUS || H5Pget_nfilters(dcpl.get()) != 0 ||
      H5Pget_external_count(dcpl.get()) != 0 || H5Tequal(type.get(), Types<T>::memory()) <= 0) {
    H5Eclear2(H5E_DEFAULT);
    return std::nullopt;
  }
  const haddr_t offset = H5Dget_offset(d.dataset.get());
  H5Eclear2(H5E_DEFAULT);  // an unallocated dataset answers HADDR_UNDEF with an error on the stack
  if (offset == HADDR_UNDEF || d.count == 0) return std::nullopt;
  hsize_t file_bytes = 0;
  {
    Handle file = checked(H5Iget_file_id(d.dataset.get()), H5Fclose, "cannot find the file of " + target);
    if (H5Fget_filesize(file.get(), &file_bytes) < 0) fail("cannot read the size of the file of " + target);
  }
  const std::uint64_t bytes = static_cast<std::uint64_t>(d.count) * sizeof(T);  // no overflow: checked above
  if (offset > file_bytes || bytes > file_bytes - offset) {
    throw Error(target + ": its data at bytes " + std::to_string(offset) + ".." + std::to_string(offset + bytes) +
                " runs past the end of the file (" + std::to_string(file_bytes) +
                " bytes); the file is damaged or was not written whole");
  }
  const std::vector<hsize_t> dims = dims_of(d, target);
  return RawExtent{static_cast<std::uint64_t>(offset), std::vector<std::size_t>(dims.begin(), dims.end())};
}

std::optional<RawFile> Group::raw_file() const {
  Lock lock;
  require_open(id_, where_);
  Handle file = checked(H5Iget_file_id(id_), H5Fclose, "cannot find the file of " + where_);
  Handle fapl = checked(H5Fget_access_plist(file.get()), H5Pclose, "cannot read the file access of " + where_);
  if (H5Pget_driver(fapl.get()) != H5FD_SEC2) return std::nullopt;
  void* handle = nullptr;
  if (H5Fget_vfd_handle(file.get(), H5P_DEFAULT, &handle) < 0 || handle == nullptr) {
    H5Eclear2(H5E_DEFAULT);
    return std::nullopt;
  }
  // A descriptor of our own, of the same open file: it outlives the library's handle, and a file
  // deleted meanwhile stays readable through it, as it does through the library.
  const int fd = ::fcntl(*static_cast<int*>(handle), F_DUPFD_CLOEXEC, 0);
  if (fd < 0) throw Error("cannot open " + where_ + " for reading: " + std::strerror(errno));
  const std::string name = where_.substr(0, where_.rfind(":/"));
  return RawFile(fd, name);
}

// ---- RawFile

RawFile::RawFile(RawFile&& other) noexcept : fd_(std::exchange(other.fd_, -1)), name_(std::move(other.name_)) {}

RawFile& RawFile::operator=(RawFile&& other) noexcept {
  if (this != &other) {
    if (fd_ >= 0) ::close(fd_);
    fd_ = std::exchange(other.fd_, -1);
    name_ = std::move(other.name_);
  }
  return *this;
}

RawFile::~RawFile() {
  if (fd_ >= 0) ::close(fd_);
}

void RawFile::read(std::uint64_t offset, void* out, std::size_t size) const {
  if (fd_ < 0) throw Error("cannot read " + name_ + ": it is not open");
  auto* to = static_cast<char*>(out);
  std::size_t done = 0;
  while (done < size) {
    const ssize_t got = ::pread(fd_, to + done, size - done, static_cast<off_t>(offset + done));
    if (got < 0 && errno == EINTR) continue;
    if (got < 0) {
      throw Error("cannot read " + name_ + " at byte " + std::to_string(offset + done) + ": " + std::strerror(errno));
    }
    if (got == 0) {
      throw Error("cannot read " + name_ + ": bytes " + std::to_string(offset) + ".." + std::to_string(offset + size) +
                  " lie past its end (truncated since it was opened?)");
    }
    done += static_cast<std::size_t>(got);
  }
}

#define SPILLWAY_H5_INSTANTIATE(T)                                  \
  template std::vector<T> Group::read<T>(const std::string&) const; \
  template void Group::read_into<T>(const std::string&, std::span<T>) const; \
  template void Group::read_rows<T>(const std::string&, std::size_t, std::size_t, std::span<T>) const; \
  template std::optional<RawExtent> Group::raw_extent<T>(const std::string&) const;
SPILLWAY_H5_INSTANTIATE(float)
SPILLWAY_H5_INSTANTIATE(double)
SPILLWAY_H5_INSTANTIATE(std::int32_t)
SPILLWAY_H5_INSTANTIATE(std::int64_t)
SPILLWAY_H5_INSTANTIATE(std::uint64_t)
SPILLWAY_H5_INSTANTIATE(std::uint8_t)
#undef SPILLWAY_H5_INSTANTIATE

std::vector<std::string> Group::read_strings(const std::string& name) const {
  Lock lock;
  const std::string target = join_where(where_, name);
  OpenDataset d = open_checked(id_, where_, name);
  Handle type = checked(H5Dget_type(d.dataset.get()), H5Tclose, "cannot read the type of " + target);
  const hid_t dataset = d.dataset.get();
  return read_string_data(
      type.get(), d.space.get(), d.count,
      [dataset](hid_t memory, void* buffer) { return H5Dread(dataset, memory, H5S_ALL, H5S_ALL, H5P_DEFAULT, buffer); },
      target);
}

// ---- Attributes

namespace {

/// Creates (replacing any existing one) a scalar attribute and writes it.
void write_scalar_attr(hid_t object, const std::string& where, const std::string& name, hid_t file_type,
                       hid_t memory_type, const void* value) {
  const std::string target = where + "@" + name;
  const htri_t exists = H5Aexists(object, name.c_str());
  if (exists < 0) fail("cannot look up attribute " + target);
  if (exists > 0 && H5Adelete(object, name.c_str()) < 0) fail("cannot replace attribute " + target);
  Handle space = checked(H5Screate(H5S_SCALAR), H5Sclose, "cannot create dataspace for " + target);
  Handle attr = checked(H5Acreate2(object, name.c_str(), file_type, space.get(), H5P_DEFAULT, H5P_DEFAULT), H5Aclose,
                        "cannot create attribute " + target);
  if (H5Awrite(attr.get(), memory_type, value) < 0) fail("cannot write attribute " + target);
  if (!attr.close()) fail("cannot write attribute " + target);
}

struct OpenAttr {
  Handle attr;
  Handle space;
  std::string target;
};

OpenAttr open_scalar_attr(hid_t object, const std::string& where, const std::string& name) {
  std::string target = where + "@" + name;
  const htri_t exists = H5Aexists(object, name.c_str());
  if (exists < 0) fail("cannot look up attribute " + target);
  if (exists == 0) throw Error("no attribute " + target);
  Handle attr = checked(H5Aopen(object, name.c_str(), H5P_DEFAULT), H5Aclose, "cannot open attribute " + target);
  Handle space = checked(H5Aget_space(attr.get()), H5Sclose, "cannot read the dataspace of " + target);
  if (element_count(space.get(), target) != 1) throw Error(target + ": expected a single value");
  return OpenAttr{std::move(attr), std::move(space), std::move(target)};
}

}  // namespace

void Group::set_attr(const std::string& name, const std::string& value) {
  Lock lock;
  require_open(id_, where_);
  check_no_nul(value, where_ + "@" + name);
  Handle type = vlen_utf8_type();
  const char* pointer = value.c_str();
  write_scalar_attr(id_, where_, name, type.get(), type.get(), &pointer);
}

void Group::set_attr(const std::string& name, std::int64_t value) {
  Lock lock;
  require_open(id_, where_);
  write_scalar_attr(id_, where_, name, H5T_STD_I64LE, H5T_NATIVE_INT64, &value);
}

void Group::set_attr(const std::string& name, double value) {
  Lock lock;
  require_open(id_, where_);
  write_scalar_attr(id_, where_, name, H5T_IEEE_F64LE, H5T_NATIVE_DOUBLE, &value);
}

bool Group::has_attr(const std::string& name) const {
  Lock lock;
  require_open(id_, where_);
  const htri_t exists = H5Aexists(id_, name.c_str());
  if (exists < 0) fail("cannot look up attribute " + where_ + "@" + name);
  return exists > 0;
}

std::string Group::attr_string(const std::string& name) const {
  Lock lock;
  require_open(id_, where_);
  OpenAttr a = open_scalar_attr(id_, where_, name);
  Handle type = checked(H5Aget_type(a.attr.get()), H5Tclose, "cannot read the type of " + a.target);
  const hid_t attr = a.attr.get();
  std::vector<std::string> values = read_string_data(
      type.get(), a.space.get(), 1, [attr](hid_t memory, void* buffer) { return H5Aread(attr, memory, buffer); },
      a.target);
  return values.front();
}

std::int64_t Group::attr_int(const std::string& name) const {
  Lock lock;
  require_open(id_, where_);
  OpenAttr a = open_scalar_attr(id_, where_, name);
  std::int64_t value = 0;
  if (H5Aread(a.attr.get(), H5T_NATIVE_INT64, &value) < 0) fail("cannot read attribute " + a.target);
  return value;
}

double Group::attr_double(const std::string& name) const {
  Lock lock;
  require_open(id_, where_);
  OpenAttr a = open_scalar_attr(id_, where_, name);
  double value = 0;
  if (H5Aread(a.attr.get(), H5T_NATIVE_DOUBLE, &value) < 0) fail("cannot read attribute " + a.target);
  return value;
}

void Group::set_dataset_attr(const std::string& dataset, const std::string& name, const std::string& value) {
  Lock lock;
  require_open(id_, where_);
  const std::string where = join_where(where_, dataset);
  check_no_nul(value, where + "@" + name);
  OpenDataset d = open_dataset(id_, where_, dataset);
  Handle type = vlen_utf8_type();
  const char* pointer = value.c_str();
  write_scalar_attr(d.dataset.get(), where, name, type.get(), type.get(), &pointer);
}

void Group::set_dataset_attr(const std::string& dataset, const std::string& name, double value) {
  Lock lock;
  require_open(id_, where_);
  OpenDataset d = open_dataset(id_, where_, dataset);
  write_scalar_attr(d.dataset.get(), join_where(where_, dataset), name, H5T_IEEE_F64LE, H5T_NATIVE_DOUBLE, &value);
}

bool Group::has_dataset_attr(const std::string& dataset, const std::string& name) const {
  Lock lock;
  require_open(id_, where_);
  OpenDataset d = open_dataset(id_, where_, dataset);
  const htri_t exists = H5Aexists(d.dataset.get(), name.c_str());
  if (exists < 0) fail("cannot look up attribute " + join_where(where_, dataset) + "@" + name);
  return exists > 0;
}

std::string Group::dataset_attr_string(const std::string& dataset, const std::string& name) const {
  Lock lock;
  require_open(id_, where_);
  OpenDataset d = open_dataset(id_, where_, dataset);
  OpenAttr a = open_scalar_attr(d.dataset.get(), join_where(where_, dataset), name);
  Handle type = checked(H5Aget_type(a.attr.get()), H5Tclose, "cannot read the type of " + a.target);
  const hid_t attr = a.attr.get();
  return read_string_data(
             type.get(), a.space.get(), 1, [attr](hid_t memory, void* buffer) { return H5Aread(attr, memory, buffer); },
             a.target)
      .front();
}

std::string Group::where() const {
  return where_;
}

// ---- File

namespace {

/// Empties a file being written whose flush failed: its contents are lost anyway, and
/// on a full disk this gives back the space that HDF5's close needs for the file's own
/// metadata. Only the default (sec2) driver's handle is a file descriptor.
void discard_contents(hid_t file) {
  Handle fapl(H5Fget_access_plist(file), H5Pclose);
  if (fapl.get() < 0 || H5Pget_driver(fapl.get()) != H5FD_SEC2) return;
  void* handle = nullptr;
  if (H5Fget_vfd_handle(file, H5P_DEFAULT, &handle) < 0 || handle == nullptr) return;
  (void)::ftruncate(*static_cast<int*>(handle), 0);
}

/// Closes a file id; returns the first error, empty if none. A file open for writing is
/// flushed first, and emptied if that fails, so that H5Fclose itself succeeds: a failed
/// H5Fclose leaves a half-closed file inside the library (see Lock).
std::string close_file(hid_t file) {
  std::string error;
  unsigned intent = 0;
  if (H5Fget_intent(file, &intent) >= 0 && (intent & H5F_ACC_RDWR) != 0 && H5Fflush(file, H5F_SCOPE_LOCAL) < 0) {
    error = take_error_stack();
    if (error.empty()) error = "cannot flush";
    discard_contents(file);
  }
  if (H5Fclose(file) < 0) {
    const std::string detail = take_error_stack();
    if (error.empty()) error = detail.empty() ? "cannot close" : detail;
  }
  H5Eclear2(H5E_DEFAULT);
  return error;
}

}  // namespace

File::File(std::int64_t file_id, std::int64_t root_id, std::string where)
    : Group(root_id, std::move(where)), file_id_(file_id) {}

File::File(File&& other) noexcept : Group(std::move(other)), file_id_(std::exchange(other.file_id_, -1)) {}

File& File::operator=(File&& other) noexcept {
  if (this != &other) {
    // Close this file first: its root group, then the file itself.
    Group::operator=(std::move(other));
    if (file_id_ >= 0) {
      Lock lock;
      (void)close_file(file_id_);
    }
    file_id_ = std::exchange(other.file_id_, -1);
  }
  return *this;
}

File::~File() {
  Lock lock;
  // The root group goes first so that the file's last open object is gone
  // when H5Fclose runs, and the file really closes here.
  if (id_ >= 0) H5Gclose(std::exchange(id_, -1));
  if (file_id_ >= 0) (void)close_file(std::exchange(file_id_, -1));
}

namespace {

/// File access properties shared by create and open.
Handle file_access(const std::string& file) {
  Handle fapl = checked(H5Pcreate(H5P_FILE_ACCESS), H5Pclose, "cannot create properties for " + file);
  // Keep HDF5's file locks where the file system has them, but do not fail on
  // file systems that lack them (NFS on render farms): our writers never share a
  // file while writing it, they write a temporary and rename.
  if (H5Pset_file_locking(fapl.get(), 1, 1) < 0) fail("cannot set properties for " + file);
  return fapl;
}

}  // namespace

File File::create(const std::filesystem::path& path) {
  Lock lock;
  const std::string name = path.string();
  Handle fapl = file_access(name);
  Handle fcpl = untimed(H5P_FILE_CREATE, name);
  Handle file = checked(H5Fcreate(name.c_str(), H5F_ACC_TRUNC, fcpl.get(), fapl.get()), H5Fclose,
                        "cannot create HDF5 file '" + name + "'");
  const hid_t root = H5Gopen2(file.get(), "/", H5P_DEFAULT);
  if (root < 0) fail("cannot open the root group of '" + name + "'");
  return File(file.release(), root, name + ":/");
}

File File::open(const std::filesystem::path& path) {
  Lock lock;
  const std::string name = path.string();
  std::error_code ec;
  // Checked first because HDF5's own message for a missing file is long and cryptic.
  if (!std::filesystem::exists(path, ec) && !ec) throw Error("cannot open HDF5 file '" + name + "': no such file");
  Handle fapl = file_access(name);
  Handle file =
      checked(H5Fopen(name.c_str(), H5F_ACC_RDONLY, fapl.get()), H5Fclose, "cannot open HDF5 file '" + name + "'");
  const hid_t root = H5Gopen2(file.get(), "/", H5P_DEFAULT);
  if (root < 0) fail("cannot open the root group of '" + name + "'");
  return File(file.release(), root, name + ":/");
}

void File::close() {
  Lock lock;
  if (file_id_ < 0 && id_ < 0) return;
  const std::string name = where_;
  std::string error;
  if (id_ >= 0 && H5Gclose(std::exchange(id_, -1)) < 0) error = take_error_stack();
  if (file_id_ >= 0) {
    const std::string closing = close_file(std::exchange(file_id_, -1));
    if (!closing.empty()) error = closing;
  }
  if (!error.empty()) throw Error("cannot close HDF5 file " + name + ": " + error);
}

}  // namespace spillway::h5
