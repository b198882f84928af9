// A thin RAII layer over the HDF5 C API, just what value (de)serialisation needs.
//
// All calls are serialised by one process-wide mutex: Debian's HDF5 is built
// thread-safe, but serialises internally anyway, and the cache is I/O bound.
#pragma once

#include <cstddef>
#include <cstdint>
#include <filesystem>
#include <optional>
#include <span>
#include <stdexcept>
#include <string>
#include <utility>
#include <vector>

namespace spillway::h5 {

/// Any HDF5 failure: the message names the file and object.
class Error : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

enum class DType { F32, F64, I32, I64, U8, U64 };

/// Where a dataset's elements lie in its file when they can be read without the library (Group::raw_extent).
struct RawExtent {
  std::uint64_t offset = 0;        ///< of element 0, in bytes from the start of the file
  std::vector<std::size_t> dims;   ///< the dataset's shape; the elements follow one another in C order
};

/// A file read with plain pread() at known offsets, outside the library and its lock, so that threads
/// read at once (Group::raw_file). Holds a descriptor of its own, so it reads the file HDF5 opened even
/// when the file is deleted or renamed meanwhile. Movable, not copyable.
class RawFile {
 public:
  RawFile() = default;
  RawFile(RawFile&& other) noexcept;
  RawFile& operator=(RawFile&& other) noexcept;
  RawFile(const RawFile&) = delete;
  RawFile& operator=(const RawFile&) = delete;
  ~RawFile();
  /// Reads `size` bytes at `offset` into `out` (thread-safe). Throws h5::Error naming the file for a read
  /// that fails or ends early (a file truncated since it was opened): never a partial buffer.
  void read(std::uint64_t offset, void* out, std::size_t size) const;
  const std::string& name() const { return name_; }

 private:
  friend class Group;
  RawFile(int fd, std::string name) : fd_(fd), name_(std::move(name)) {}
  int fd_ = -1;
  std::string name_;
};

/// A group (or the root group of a file). Movable, not copyable.
class Group {
 public:
  Group() = default;
  Group(Group&& other) noexcept;
  Group& operator=(Group&& other) noexcept;
  Group(const Group&) = delete;
  Group& operator=(const Group&) = delete;
  virtual ~Group();

  Group create_group(const std::string& name);
  Group open_group(const std::string& name) const;
  bool has(const std::string& name) const;
  std::vector<std::string> children() const;

  // Datasets: contiguous, uncompressed, written in one call. `shape` empty means 1-D of data.size().
  void write(const std::string& name, std::span<const float> data, std::vector<std::size_t> shape = {});
  void write(const std::string& name, std::span<const double> data, std::vector<std::size_t> shape = {});
  void write(const std::string& name, std::span<const std::int32_t> data, std::vector<std::size_t> shape = {});
  void write(const std::string& name, std::span<const std::int64_t> data, std::vector<std::size_t> shape = {});
  void write(const std::string& name, std::span<const std::uint64_t> data, std::vector<std::size_t> shape = {});
  void write(const std::string& name, std::span<const std::uint8_t> data, std::vector<std::size_t> shape = {});
  void write_strings(const std::string& name, const std::vector<std::string>& data);

  /// Shape of a dataset. Throws, as read() does, for a dataset whose declared size the file
  /// cannot hold (so a lazy loader that checks shapes first refuses a damaged file up front).
  std::vector<std::size_t> shape(const std::string& name) const;
  /// Reads a whole dataset, converting to T where HDF5 can. Throws if missing.
  template <class T>
  std::vector<T> read(const std::string& name) const;
  /// Reads a whole dataset into caller memory of exactly the dataset's element count.
  template <class T>
  void read_into(const std::string& name, std::span<T> out) const;
  std::vector<std::string> read_strings(const std::string& name) const;
  /// Reads rows [first, first + count) of a dataset's leading dimension into `out`, which holds exactly
  /// `count` rows (for an [F, n, 3] dataset, count * n * 3 elements): part of a dataset without the rest.
  /// Throws h5::Error naming the dataset on rows outside it or a buffer of another size.
  template <class T>
  void read_rows(const std::string& name, std::size_t first, std::size_t count, std::span<T> out) const;
  /// Where the dataset's elements lie in the file, when its bytes are T's as they are in memory: stored
  /// contiguously, unfiltered (not compressed), allocated, and of T's native type. Then RawFile::read of
  /// its bytes gives what read() gives. Empty otherwise (chunked, compressed, another type or byte order):
  /// read those through the library. Throws h5::Error for an extent that runs past the end of the file.
  template <class T>
  std::optional<RawExtent> raw_extent(const std::string& name) const;
  /// The file this group is in, for RawFile reads; empty when the library reads it through a driver
  /// other than plain POSIX file access.
  std::optional<RawFile> raw_file() const;

  /// Another handle to this same group, for a value that reads its file lazily, after the File that
  /// opened it is closed: HDF5 keeps a file open while any of its objects is open, so the file stays
  /// open (read-only, as it was opened) for as long as this handle lives. On POSIX systems an open file
  /// deleted meanwhile (a cache entry collected by another process) stays readable until then.
  Group reopen() const;

  // Attributes on this group.
  void set_attr(const std::string& name, const std::string& value);
  void set_attr(const std::string& name, std::int64_t value);
  void set_attr(const std::string& name, double value);
  bool has_attr(const std::string& name) const;
  std::string attr_string(const std::string& name) const;
  std::int64_t attr_int(const std::string& name) const;
  double attr_double(const std::string& name) const;

  // Attributes on a dataset of this group (units, descriptions: what h5py shows as dataset.attrs).
  void set_dataset_attr(const std::string& dataset, const std::string& name, const std::string& value);
  void set_dataset_attr(const std::string& dataset, const std::string& name, double value);
  bool has_dataset_attr(const std::string& dataset, const std::string& name) const;
  std::string dataset_attr_string(const std::string& dataset, const std::string& name) const;

  /// Where this group lives, for messages ("file.h5:/a/b").
  std::string where() const;

 protected:
  Group(std::int64_t id, std::string where);
  std::int64_t id_ = -1;
  std::string where_;
};

class File : public Group {
 public:
  File() = default;
  // Not defaulted: a defaulted move would copy file_id_, and two Files would close it.
  File(File&& other) noexcept;
  File& operator=(File&& other) noexcept;
  ~File() override;
  /// Creates (truncating) a file for writing.
  static File create(const std::filesystem::path& path);
  /// Opens an existing file read-only. Throws h5::Error if it is not a readable HDF5 file.
  static File open(const std::filesystem::path& path);
  /// Flushes and closes; errors surface here rather than being lost in a destructor.
  void close();

 private:
  File(std::int64_t file_id, std::int64_t root_id, std::string where);
  std::int64_t file_id_ = -1;
};

}  // namespace spillway::h5
