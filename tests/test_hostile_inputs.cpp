// Hostile inputs and a hostile machine (issue 15): a full disk, files whose headers declare
// more than they hold, frame counts no run could store, and an interrupt in the middle of
// an OpenVDB-heavy node. Each case runs the real program on files this test writes, and
// checks the exit, the message, the peak memory of the run and what is left on disk.
#include <gtest/gtest.h>
#include <hdf5.h>
#include <signal.h>
#include <sys/mount.h>
#include <sys/resource.h>
#include <sys/wait.h>
#include <unistd.h>

#include <array>
#include <bit>
#include <chrono>
#include <csignal>
#include <cstdint>
#include <cstring>
#include <fstream>
#include <iterator>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include "process_util.hpp"
#include "spillway/h5.hpp"
#include "test_util.hpp"

namespace {

namespace fs = std::filesystem;
using spillway::testing::contains;
using spillway::testing::cpu_seconds;
using spillway::testing::peak_so_far_kb;
using spillway::testing::read_text;
using spillway::testing::temporaries;
using spillway::testing::TempDir;
using spillway::testing::write_text;

/// Handled means under 1 GB at its peak (issue 15).
constexpr long kPeakLimitKb = 1024 * 1024;

struct Outcome {
  int exit_code = -1;  ///< -signal if killed by one
  std::string err;
  long peak_kb = 0;  ///< the child's peak resident memory
  double seconds = 0;
};

struct Limits {
  rlim_t file_size = RLIM_INFINITY;  ///< RLIMIT_FSIZE, with SIGXFSZ ignored so writes fail with EFBIG
};

/// Starts spillway (with the test plugin) in `dir`; the child gets `limits`.
pid_t start(const std::vector<std::string>& args, const fs::path& dir, const fs::path& err_file, Limits limits = {}) {
  std::vector<std::string> argv = {spillway::testing::spillway_bin(), "--plugin", spillway::testing::test_plugin()};
  argv.insert(argv.end(), args.begin(), args.end());
  std::vector<char*> cargv;
  for (auto& a : argv) cargv.push_back(a.data());
  cargv.push_back(nullptr);
  const pid_t pid = fork();
  if (pid == 0) {
    if (chdir(dir.c_str()) != 0) _exit(126);
    std::FILE* err = std::freopen(err_file.c_str(), "w", stderr);
    std::FILE* out = std::freopen("/dev/null", "w", stdout);
    if (err == nullptr || out == nullptr) _exit(126);
    if (limits.file_size != RLIM_INFINITY) {
      std::signal(SIGXFSZ, SIG_IGN);
      const rlimit lim{limits.file_size, limits.file_size};
      if (setrlimit(RLIMIT_FSIZE, &lim) != 0) _exit(126);
    }
    execv(cargv[0], cargv.data());
    _exit(127);
  }
  return pid;
}

Outcome finish(pid_t pid, const fs::path& err_file, std::chrono::steady_clock::time_point t0) {
  int status = 0;
  rusage usage{};
  wait4(pid, &status, 0, &usage);
  Outcome r;
  r.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  r.exit_code = WIFEXITED(status) ? WEXITSTATUS(status) : -WTERMSIG(status);
  r.peak_kb = usage.ru_maxrss;
  r.err = read_text(err_file);
  return r;
}

Outcome run(const std::vector<std::string>& args, const fs::path& dir, Limits limits = {}) {
  const fs::path err_file = dir / ".stderr";
  const auto t0 = std::chrono::steady_clock::now();
  return finish(start(args, dir, err_file, limits), err_file, t0);
}

/// Cache entries (folders with a manifest) of one node type.
std::size_t entries(const fs::path& cache, const std::string& type) {
  std::size_t n = 0;
  std::error_code ec;
  for (auto it = fs::directory_iterator(cache / type, ec); !ec && it != fs::directory_iterator(); ++it) {
    n += fs::exists(it->path() / "manifest.json") ? 1 : 0;
  }
  return n;
}

/// 2,000,000 floats (8 MB) written as .h5 to `output`.
std::string noise_graph(const std::string& output) {
  return "spillway: 1\nnodes:\n  noise:\n    type: test.Noise\n    params: {count: 2000000, seed: 7}\n"
         "  write:\n    type: Writer\n    inputs: {value: noise.out}\n    params: {path: \"" + output + "\"}\n"
         "outputs: [write]\n";
}

// ---- A full disk

/// A 4 MiB tmpfs, unmounted at the end; `ok()` is false (with the reason) where none can be mounted.
class SmallTmpfs {
 public:
  explicit SmallTmpfs(const fs::path& at) : at_(at) {
    fs::create_directories(at);
    if (geteuid() != 0) {
      why_ = "mounting a tmpfs needs root";
    } else if (mount("tmpfs", at.c_str(), "tmpfs", 0, "size=4m") != 0) {
      why_ = std::string("cannot mount a tmpfs: ") + std::strerror(errno);
    }
  }
  ~SmallTmpfs() {
    if (why_.empty()) umount2(at_.c_str(), MNT_DETACH);
  }
  bool ok() const { return why_.empty(); }
  const std::string& why() const { return why_; }

 private:
  fs::path at_;
  std::string why_;
};

TEST(FullDisk, AnOutputOnAFullFileSystemFailsCleanly) {
  TempDir dir;
  SmallTmpfs full(dir / "full");
  if (!full.ok()) GTEST_SKIP() << full.why() << "; FileSizeLimit tests the same path with RLIMIT_FSIZE";
  write_text(dir / "g.yaml", noise_graph((dir / "full/n.h5").string()));
  const Outcome r = run({"run", "g.yaml", "--cache-dir", (dir / "cache").string(), "--report", "report.json"}, dir.path());
  EXPECT_EQ(r.exit_code, 1) << r.err;  // not a signal at exit
  EXPECT_TRUE(contains(r.err, "node 'write'")) << r.err;
  EXPECT_TRUE(contains(r.err, "No space left on device")) << r.err;
  EXPECT_FALSE(contains(r.err, "errno =")) << "HDF5's raw driver message reached the user: " << r.err;
  EXPECT_FALSE(fs::exists(dir / "full/n.h5"));
  EXPECT_TRUE(temporaries(dir / "full").empty());
  EXPECT_TRUE(fs::exists(dir / "report.json"));
}

TEST(FullDisk, ACacheOnAFullFileSystemIsAWarningAndLeavesNoEntry) {
  TempDir dir;
  SmallTmpfs full(dir / "full");
  if (!full.ok()) GTEST_SKIP() << full.why() << "; FileSizeLimit tests the same path with RLIMIT_FSIZE";
  write_text(dir / "g.yaml", noise_graph("out/n.h5"));
  const Outcome r = run({"run", "g.yaml", "--cache-dir", (dir / "full/cache").string()}, dir.path());
  // The outputs are whole; only the cache could not keep the noise: a warning, not a failure.
  EXPECT_EQ(r.exit_code, 0) << r.err;
  EXPECT_TRUE(contains(r.err, "could not write the cache entry of node 'noise'")) << r.err;
  EXPECT_TRUE(contains(r.err, "No space left on device")) << r.err;
  EXPECT_EQ(entries(dir / "full/cache", "test.Noise"), 0u);
  EXPECT_TRUE(temporaries(dir / "full").empty());
  EXPECT_TRUE(spillway::h5::File::open(dir / "out/n.h5").has("data"));
}

TEST(FileSizeLimit, WritesFailingWithEfbigFailCleanlyInTheCacheAndTheOutput) {
  // The same failures as a full disk, where no tmpfs can be mounted: every file the run
  // writes is limited to 1 MiB, so the 8 MB entry and output fail part-way.
  TempDir dir;
  write_text(dir / "g.yaml", noise_graph("out/n.h5"));
  const Outcome r = run({"run", "g.yaml", "--cache-dir", "cache", "--report", "report.json"}, dir.path(),
                    Limits{1 << 20});
  EXPECT_EQ(r.exit_code, 1) << r.err;
  EXPECT_TRUE(contains(r.err, "could not write the cache entry of node 'noise'")) << r.err;
  EXPECT_TRUE(contains(r.err, "node 'write'")) << r.err;
  EXPECT_TRUE(contains(r.err, "File too large")) << r.err;
  EXPECT_FALSE(fs::exists(dir / "out/n.h5"));
  EXPECT_EQ(entries(dir / "cache", "test.Noise"), 0u);
  EXPECT_TRUE(temporaries(dir.path()).empty());
  EXPECT_TRUE(fs::exists(dir / "report.json"));
}

// ---- HDF5 files that declare more than they hold

std::string load_db_graph(const std::string& file) {
  return "spillway: 1\nnodes:\n  db:\n    type: GroupDB\n    params: {file: " + file + "}\noutputs: [db]\n";
}

/// The attributes a group database's root needs to reach its groups.
void db_root(spillway::h5::File& f, std::int64_t groups) {
  f.set_attr("type", std::string("group_db"));
  f.set_attr("schema_version", std::int64_t{2});
  f.set_attr("groups", groups);
}

TEST(HostileH5, AGroupCountTheFileDoesNotHoldIsRefusedBeforeAllocating) {
  // The last group's name is there, so the name check alone passes; the 9,999,999 others are not.
  TempDir dir;
  {
    auto f = spillway::h5::File::create(dir / "db.h5");
    db_root(f, 10000000);
    f.create_group("group_9999999");
    f.close();
  }
  write_text(dir / "load.yaml", load_db_graph("db.h5"));
  const Outcome r = run({"run", "load.yaml", "--cache", "off"}, dir.path());
  EXPECT_EQ(r.exit_code, 1) << r.err;
  EXPECT_TRUE(contains(r.err, "says it holds 10000000 groups, but 1 are in the file")) << r.err;
  EXPECT_LT(r.peak_kb, kPeakLimitKb);
}

TEST(HostileH5, ADatasetDeclaredLargerThanItsFileIsRefusedNamingFileAndDataset) {
  // 'ids' declares 4e8 uint64 (3.2 GB) in a file of a few KB: no data was ever written.
  TempDir dir;
  const fs::path file = dir / "db.h5";
  {
    auto f = spillway::h5::File::create(file);
    db_root(f, 1);
    auto g = f.create_group("group_000000");
    g.set_attr("capture_frame", std::int64_t{0});
    g.set_attr("first_frame", std::int64_t{0});
    f.close();
  }
  {
    const hid_t h = H5Fopen(file.c_str(), H5F_ACC_RDWR, H5P_DEFAULT);
    ASSERT_GE(h, 0);
    const hsize_t dims[1] = {400000000};
    const hid_t space = H5Screate_simple(1, dims, nullptr);
    const hid_t d = H5Dcreate2(h, "group_000000/ids", H5T_STD_U64LE, space, H5P_DEFAULT, H5P_DEFAULT, H5P_DEFAULT);
    ASSERT_GE(d, 0);
    H5Dclose(d);
    H5Sclose(space);
    H5Fclose(h);
  }
  ASSERT_LT(fs::file_size(file), 100000u);
  write_text(dir / "load.yaml", load_db_graph("db.h5"));
  const Outcome r = run({"run", "load.yaml", "--cache", "off"}, dir.path());
  EXPECT_EQ(r.exit_code, 1) << r.err;
  EXPECT_TRUE(contains(r.err, "db.h5:/group_000000/ids: declares 400000000 elements")) << r.err;
  EXPECT_TRUE(contains(r.err, "the file holds no data for it")) << r.err;
  EXPECT_LT(r.peak_kb, kPeakLimitKb);
  // The library itself refuses before sizing a buffer, whoever reads.
  const auto f = spillway::h5::File::open(file);
  EXPECT_THROW((void)f.open_group("group_000000").read<std::uint64_t>("ids"), spillway::h5::Error);
}

// ---- Mesh headers that declare more than the file holds

/// A tank of water with a mesh obstacle in it; the solver reads the mesh.
std::string mesh_graph(const std::string& mesh) {
  return "spillway: 1\nnodes:\n  water:\n    type: Emitter\n"
         "    params: {kind: block, lower: [0, 0, 0], upper: [0.1, 0.1, 0.1]}\n"
         "  m:\n    type: MeshBoundary\n    params: {file: " + mesh + ", scale: 0.2, translate: [0.5, 0.5, 0.5]}\n"
         "  sim:\n    type: SPHSolver\n    inputs: {emitters: water.emitters, boundaries: m.boundaries}\n"
         "    params: {domain_lower: [-1, -1, -1], domain_upper: [2, 2, 2], duration: 0.01}\noutputs: [sim]\n";
}

std::string le32(std::uint32_t v) { return std::string(reinterpret_cast<const char*>(&v), 4); }
std::string le_float(float v) { return std::string(reinterpret_cast<const char*>(&v), 4); }

const char* kPlyHeader =
    "element vertex 3\nproperty float x\nproperty float y\nproperty float z\n"
    "element face 1\nproperty list uint int vertex_indices\nend_header\n";

void expect_refused_mesh(const TempDir& dir, const std::string& name, const std::string& message) {
  write_text(dir / "g.yaml", mesh_graph(name));
  const Outcome r = run({"run", "g.yaml", "--cache", "off"}, dir.path());
  EXPECT_EQ(r.exit_code, 1) << name << ": " << r.err;
  EXPECT_TRUE(contains(r.err, "node 'sim': boundary 0 (mesh): mesh '" + (dir / name).string() + "'")) << r.err;
  EXPECT_TRUE(contains(r.err, message)) << name << ": " << r.err;
  EXPECT_TRUE(contains(r.err, "the 'file' of the MeshBoundary")) << r.err;
  EXPECT_LT(r.peak_kb, kPeakLimitKb) << name;
}

TEST(HostileMesh, APlyFaceListingMoreIndicesThanTheFileHoldsIsRefused) {
  TempDir dir;
  // Binary: one face whose list count says 5e8 (a 2 GB index list) in a 220-byte file.
  std::string binary = std::string("ply\nformat binary_little_endian 1.0\n") + kPlyHeader;
  for (float v : {0.f, 0.f, 0.f, 1.f, 0.f, 0.f, 0.f, 1.f, 0.f}) binary += le_float(v);
  binary += le32(500000000) + le32(0) + le32(1) + le32(2);
  write_text(dir / "list.ply", binary);
  expect_refused_mesh(dir, "list.ply", "face 0 of the PLY lists 500000000 items, more than the 12 bytes left can hold");
  // ASCII, the same face.
  write_text(dir / "ascii.ply", std::string("ply\nformat ascii 1.0\n") + kPlyHeader +
                                    "0 0 0\n1 0 0\n0 1 0\n500000000 0 1 2\n");
  expect_refused_mesh(dir, "ascii.ply", "face 0 of the PLY lists 500000000 items");
  // A vertex count of 1e8 with three vertices' data.
  std::string many = std::string("ply\nformat binary_little_endian 1.0\nelement vertex 100000000\nproperty float x\n"
                                 "property float y\nproperty float z\nend_header\n") + std::string(36, '\0');
  write_text(dir / "vertices.ply", many);
  expect_refused_mesh(dir, "vertices.ply", "the PLY header declares 100000000 vertex items of at least 12 bytes");
  // A property type no PLY has (CGAL reads on with the layout unknown; found by the mesh reader's fuzzer
  // beside an element of 5e10 items, which CGAL read item by item for minutes).
  write_text(dir / "unknown_type.ply", std::string("ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\n"
                                                   "property fl0at y\nproperty float z\nelement fa@ce 47777777777\n"
                                                   "property list uchar int vertex_indices\nend_header\n"
                                                   "0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n"));
  expect_refused_mesh(dir, "unknown_type.ply", "element 'vertex' has type 'fl0at', which is no PLY type");
  write_text(dir / "no_end.ply", "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nelement face 4777777777\n");
  expect_refused_mesh(dir, "no_end.ply", "the PLY header has no end_header line");
  write_text(dir / "no_properties.ply", "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\n"
                                        "property float z\nelement face 47777777777\nend_header\n0 0 0\n1 0 0\n0 1 0\n");
  expect_refused_mesh(dir, "no_properties.ply", "the PLY header declares 47777777777 items of element 'face'");
  // A word where CGAL expects a number (it left a list's count unset: a resize to 1.8e9, the fuzzer's).
  write_text(dir / "word.ply", "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\n"
                               "property float z\nelement face 1\nproperty list uchar int vertex_indices\nend_header\n"
                               "0 0 0\n1 0 0\n0 1 0\n3 0 one 2\n");
  expect_refused_mesh(dir, "word.ply", "face 0 of the PLY holds 'one' where a number belongs");
  // A count past 64 bits (which CGAL's unsigned read may still take; the fuzzer's), and lines that are no
  // PLY keyword, or a format that is none (CGAL read on past both, as ASCII).
  write_text(dir / "unknown_keyword.ply", "ply\nproper binary_little_endian 1.0\nelement vertex 3\nproperty float x\n"
                                          "end_header\n");
  expect_refused_mesh(dir, "unknown_keyword.ply", "line 2 of the PLY header begins with 'proper', which is no PLY keyword");
  write_text(dir / "unknown_format.ply", "ply\nformat scaii 1.0\nelement vertex 3\nproperty float x\nend_header\n0\n0\n0\n");
  expect_refused_mesh(dir, "unknown_format.ply", "the PLY header's format is 'scaii', not ascii");
  write_text(dir / "wide_count.ply", "ply\nformat binary_little_endian 1.0\nelement vertex 111111111111111111111111\n"
                                     "property float x\nend_header\n");
  expect_refused_mesh(dir, "wide_count.ply", "the PLY header gives element 'vertex' no valid count ('111111111111111111111111')");
}

TEST(HostileMesh, AnOffDeclaringMoreVerticesOrIndicesThanTheFileHoldsIsRefused) {
  TempDir dir;
  write_text(dir / "vertices.off", "OFF\n# a hostile header\n100000000 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n");
  expect_refused_mesh(dir, "vertices.off", "the OFF header declares 100000000 vertices and 1 faces");
  write_text(dir / "face.off", "OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n500000000 0 1 2\n");
  expect_refused_mesh(dir, "face.off", "face 0 of the OFF lists 500000000 vertices");
  // An index past the integers (CGAL's scanner would convert it through a double: undefined
  // behaviour, found by the mesh reader's fuzzer), a negative one, and one past the vertices.
  write_text(dir / "huge_index.off", "OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 " + std::string(50, '7') + " 2\n");
  expect_refused_mesh(dir, "huge_index.off", "face 0 of the OFF refers to vertex '7777777777");
  write_text(dir / "negative_index.off", "OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 -1 2\n");
  expect_refused_mesh(dir, "negative_index.off", "refers to vertex '-1', which is no vertex of the file: it has 3");
  write_text(dir / "past_index.off", "OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 3\n");
  expect_refused_mesh(dir, "past_index.off", "refers to vertex '3', which is no vertex of the file");
  write_text(dir / "exponent_count.off", "OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n1e30 0 1 2\n");
  expect_refused_mesh(dir, "exponent_count.off", "face 0 of the OFF begins with '1e30', not a whole number");
  // An edge count CGAL doubles in an int (undefined behaviour past 2^30, found by the mesh reader's
  // fuzzer): in an ASCII header, and in a binary one's big-endian counts (the fuzzer's own header shape).
  write_text(dir / "edges.off", "OFF\n3 1 1500000000\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n");
  expect_refused_mesh(dir, "edges.off", "the OFF header declares 3 vertices and 1 faces");
  write_text(dir / "binary_edges.off", std::string("OFF\nBINARY# a comment\n") + std::string("\0\0\0\3\0\0\0\1BBBB", 12) +
                                           std::string(64, '\0'));
  expect_refused_mesh(dir, "binary_edges.off", "the binary OFF header declares 3 vertices, 1 faces and 1111638594 edges");
  // Counts right after the keyword's ending character, where CGAL reads them (the fuzzer's).
  write_text(dir / "glued.off", "OFF\xfa" "88888880 0 0\nv 1 0 0\nv 1 1 0\n");
  expect_refused_mesh(dir, "glued.off", "the OFF header declares 88888880 vertices and 0 faces");
  write_text(dir / "colours.off", "COFF\n3 1 0\n0 0 0 1 0 0 1\n1 0 0 1 0 0 1\n0 1 0 1 0 0 1\n3 0 1 2\n");
  expect_refused_mesh(dir, "colours.off", "is a 'COFF' file: only plain OFF meshes are read");
  write_text(dir / "binary_short.off", "OFF BINARY\n\1\2");
  expect_refused_mesh(dir, "binary_short.off", "the binary OFF header ends before its vertex, face and edge counts");
}

TEST(HostileMesh, WholeMeshesStillLoad) {
  // The same checks pass the meshes that are whole, ASCII and binary.
  TempDir dir;
  for (const char* name : {"cube.ply", "cube.off", "icosahedron.off"}) {
    fs::copy_file(spillway::testing::source_dir() / "tests/data/meshes" / name, dir / name);
    write_text(dir / "g.yaml", mesh_graph(name));
    const Outcome r = run({"run", "g.yaml", "--cache", "off"}, dir.path());
    EXPECT_EQ(r.exit_code, 0) << name << ": " << r.err;
  }
  std::string binary = std::string("ply\nformat binary_little_endian 1.0\nelement vertex 4\nproperty float x\n"
                                   "property float y\nproperty float z\nelement face 4\n"
                                   "property list uchar int vertex_indices\nend_header\n");
  for (float v : {0.f, 0.f, 0.f, 1.f, 0.f, 0.f, 0.f, 1.f, 0.f, 0.f, 0.f, 1.f}) binary += le_float(v);
  for (const auto& f : std::vector<std::vector<std::uint32_t>>{{0, 2, 1}, {0, 1, 3}, {0, 3, 2}, {1, 2, 3}}) {
    binary += '\3';
    for (std::uint32_t i : f) binary += le32(i);
  }
  write_text(dir / "tetra.ply", binary);
  write_text(dir / "g.yaml", mesh_graph("tetra.ply"));
  const Outcome r = run({"run", "g.yaml", "--cache", "off"}, dir.path());
  EXPECT_EQ(r.exit_code, 0) << r.err;
  // The same tetrahedron as a binary OFF (big-endian counts, coordinates and faces).
  const auto be32 = [](std::uint32_t v) {
    return std::string{static_cast<char>(v >> 24), static_cast<char>(v >> 16), static_cast<char>(v >> 8),
                       static_cast<char>(v)};
  };
  std::string off = "OFF BINARY\n" + be32(4) + be32(4) + be32(0);
  for (float v : {0.f, 0.f, 0.f, 1.f, 0.f, 0.f, 0.f, 1.f, 0.f, 0.f, 0.f, 1.f}) off += be32(std::bit_cast<std::uint32_t>(v));
  for (const auto& f : std::vector<std::vector<std::uint32_t>>{{0, 2, 1}, {0, 1, 3}, {0, 3, 2}, {1, 2, 3}}) {
    off += be32(3);
    for (std::uint32_t i : f) off += be32(i);
  }
  write_text(dir / "tetra.off", off);
  write_text(dir / "g.yaml", mesh_graph("tetra.off"));
  const Outcome b = run({"run", "g.yaml", "--cache", "off"}, dir.path());
  EXPECT_EQ(b.exit_code, 0) << b.err;
}

// ---- Frame counts no run could store

std::string empty_solver(const std::string& duration, const std::string& fps) {
  // An inflow that starts after the end: a scene with no water at all.
  return "spillway: 1\nnodes:\n  inflow:\n    type: Emitter\n"
         "    params: {kind: inflow, center: [0.5, 0.5, 0.5], width: 0.1, height: 0.1, start: 1e7}\n"
         "  sim:\n    type: SPHSolver\n    inputs: {emitters: inflow.emitters}\n"
         "    params: {domain_lower: [0, 0, 0], domain_upper: [1, 1, 1], duration: " + duration + ", fps: " + fps +
         "}\noutputs: [sim]\n";
}

TEST(HostileFrames, AFrameCountBeyondTheBoundIsRefusedWhenTheGraphLoads) {
  TempDir dir;
  for (const auto& [duration, fps, frames] : std::vector<std::array<std::string, 3>>{
           {"1e6", "1e4", "10000000001"}, {"1000", "1e4", "10000001"}}) {
    write_text(dir / "g.yaml", empty_solver(duration, fps));
    const Outcome r = run({"validate", "g.yaml"}, dir.path());
    EXPECT_EQ(r.exit_code, 2) << r.err;
    EXPECT_TRUE(contains(r.err, "g.yaml:9:")) << r.err;  // the line of the solver's params
    EXPECT_TRUE(contains(r.err, "duration x fps gives " + frames + " frames, more than the 1000000")) << r.err;
    EXPECT_TRUE(contains(r.err, "shorten duration to at most 99.9999 s at fps 10000")) << r.err;
    EXPECT_LT(r.peak_kb, kPeakLimitKb);
  }
}

TEST(HostileFrames, EmptyFramesUnderTheBoundRunInBoundedMemory) {
  // 200,001 frames of no water: memory for the frames made, nothing reserved for the rest.
  TempDir dir;
  write_text(dir / "g.yaml", empty_solver("20", "1e4"));
  const Outcome r = run({"run", "g.yaml", "--cache", "off"}, dir.path());
  EXPECT_EQ(r.exit_code, 0) << r.err;
  EXPECT_LT(r.peak_kb, 400 * 1024);
}

// ---- An interrupt in the middle of an OpenVDB-heavy node

/// Waits until the process has computed for `seconds` of CPU time: then it is inside the
/// node whatever the machine's speed or load. False if it ended or a minute passed first.
bool wait_for_cpu(pid_t pid, double seconds) {
  const auto t0 = std::chrono::steady_clock::now();
  while (std::chrono::steady_clock::now() - t0 < std::chrono::seconds(60)) {
    const double used = cpu_seconds(pid);
    if (used < 0.0) return false;
    if (used >= seconds) return true;
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  return false;
}

TEST(Interrupt, SigintInsideALargeMarchingCubesFrameStopsWithinSeconds) {
  // 68,000 particles splatted on a 1 mm grid with a 3 cm kernel: about 30 s of splatting on
  // two cores, all inside one node's compute, where nothing listened for an interrupt.
  TempDir dir;
  write_text(dir / "g.yaml", R"(spillway: 1
frames: 0:0
nodes:
  water:
    type: Emitter
    params: {kind: block, lower: [0, 0, 0], upper: [0.4, 0.4, 0.4]}
  sim:
    type: SPHSolver
    inputs: {emitters: water.emitters}
    params: {domain_lower: [-0.1, -0.1, -0.1], domain_upper: [0.5, 0.5, 0.5], duration: 0, particle_radius: 0.005}
  replay:
    type: Replay
    inputs: {frames: sim.frames}
  surface:
    type: MarchingCubes
    inputs: {particles: replay.particles}
    params: {voxel_size: 0.001, kernel_radius: 0.03, particle_spacing: 0.01, memory_limit_mb: 100000}
  write:
    type: Writer
    inputs: {value: surface.mesh}
    params: {path: "out/s.{frame:04d}.ply"}
outputs: [write]
)");
  // The particles first, cached, so that the interrupted run goes straight into the surface.
  ASSERT_EQ(run({"run", "g.yaml", "--target", "replay", "--cache-dir", "cache"}, dir.path()).exit_code, 0);
  const fs::path err_file = dir / ".stderr";
  const auto t0 = std::chrono::steady_clock::now();
  const pid_t pid = start({"run", "g.yaml", "--cache-dir", "cache", "--report", "report.json"}, dir.path(), err_file);
  // The cached particles load in well under a second of CPU; the splatting takes about 50.
  ASSERT_TRUE(wait_for_cpu(pid, 3.0)) << "the run ended before it was interrupted";
  const long before_kb = peak_so_far_kb(pid);
  const auto interrupted_at = std::chrono::steady_clock::now();
  ASSERT_EQ(kill(pid, SIGINT), 0);
  const Outcome r = finish(pid, err_file, t0);
  const double stop_seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - interrupted_at).count();
  EXPECT_EQ(r.exit_code, 1) << r.err;
  EXPECT_TRUE(contains(r.err, "interrupted")) << r.err;
  EXPECT_LT(stop_seconds, 3.0) << "the run went on after the interrupt: " << r.err;
  // It stopped in the surface, not after it, and grew by little once told to stop.
  EXPECT_TRUE(contains(r.err, "surface                  MarchingCubes      none")) << r.err;
  ASSERT_GT(before_kb, 0);
  EXPECT_LT(r.peak_kb - before_kb, 50 * 1024) << "grew after the interrupt";
  EXPECT_FALSE(fs::exists(dir / "out"));
  EXPECT_TRUE(temporaries(dir.path()).empty());
  EXPECT_EQ(entries(dir / "cache", "MarchingCubes"), 0u);
  EXPECT_TRUE(contains(read_text(dir / "report.json"), "\"interrupted\": true"));
}

TEST(Interrupt, SigintWhileSamplingALargeMeshBoundaryStopsWithinSeconds) {
  // A unit icosahedron's shell at 3 mm spacing: about 15 s of CGAL distance queries on two
  // cores inside the solver's scene setup, before its first step checks for an interrupt.
  TempDir dir;
  fs::copy_file(spillway::testing::source_dir() / "tests/data/meshes/icosahedron.off", dir / "icosahedron.off");
  write_text(dir / "g.yaml", R"(spillway: 1
nodes:
  water:
    type: Emitter
    params: {kind: block, lower: [-2, -2, -2], upper: [-1.9, -1.9, -1.9]}
  m:
    type: MeshBoundary
    params: {file: icosahedron.off}
  sim:
    type: SPHSolver
    inputs: {emitters: water.emitters, boundaries: m.boundaries}
    params: {domain_lower: [-2.1, -2.1, -2.1], domain_upper: [2, 2, 2], duration: 0, particle_radius: 0.0015}
outputs: [sim]
)");
  const fs::path err_file = dir / ".stderr";
  const auto t0 = std::chrono::steady_clock::now();
  const pid_t pid = start({"run", "g.yaml", "--cache-dir", "cache"}, dir.path(), err_file);
  // Start-up takes well under a second of CPU; the sampling about 7.
  ASSERT_TRUE(wait_for_cpu(pid, 1.5)) << "the run ended before it was interrupted";
  const long before_kb = peak_so_far_kb(pid);
  const auto interrupted_at = std::chrono::steady_clock::now();
  ASSERT_EQ(kill(pid, SIGINT), 0);
  const Outcome r = finish(pid, err_file, t0);
  const double stop_seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - interrupted_at).count();
  EXPECT_EQ(r.exit_code, 1) << r.err;
  EXPECT_TRUE(contains(r.err, "interrupted")) << r.err;
  EXPECT_LT(stop_seconds, 3.0) << "the run went on after the interrupt: " << r.err;
  ASSERT_GT(before_kb, 0);
  EXPECT_LT(r.peak_kb - before_kb, 50 * 1024) << "grew after the interrupt";
  EXPECT_EQ(entries(dir / "cache", "SPHSolver"), 0u);
  EXPECT_TRUE(temporaries(dir.path()).empty());
}

}  // namespace
