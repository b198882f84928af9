#include "distributed.hpp"

#include <dlfcn.h>
#include <unistd.h>

#include <cstdlib>
#include <filesystem>
#include <stdexcept>

namespace spillway::cli {

namespace {

using StartFn = Communicator* (*)(int*, char***, std::string*);
using StopFn = void (*)(Communicator*);

Communicator* g_comm = nullptr;
StopFn g_stop = nullptr;

int env_int(const char* name) {
  const char* v = std::getenv(name);
  if (!v || !*v) return 0;
  char* end = nullptr;
  long n = std::strtol(v, &end, 10);
  return (end && *end == '\0' && n > 0 && n < (1 << 24)) ? static_cast<int>(n) : 0;
}

std::filesystem::path self_dir() {
  std::error_code ec;
  auto exe = std::filesystem::read_symlink("/proc/self/exe", ec);
  return ec ? std::filesystem::path() : exe.parent_path();
}

}  // namespace

int launched_ranks() {
  if (const char* off = std::getenv("SPILLWAY_MPI"); off && std::string(off) == "0") return 1;
  if (int n = env_int("OMPI_COMM_WORLD_SIZE")) return n;
  if (int n = env_int("PMI_SIZE")) return n;
  if (std::getenv("PMIX_RANK"))
    if (int n = env_int("SLURM_STEP_NUM_TASKS")) return n;
  return 1;
}

void start_distributed(int* argc, char*** argv) {
  const int ranks = launched_ranks();
  if (ranks <= 1) return;
  std::vector<std::filesystem::path> candidates;
  const char* lib = std::getenv("SPILLWAY_MPI_LIB");
  if (lib && *lib) candidates.emplace_back(lib);  // only this one when set
  const auto dir = self_dir();
  if (!(lib && *lib) && !dir.empty()) {
    candidates.push_back(dir / "../lib/libspillway_mpi.so");
    candidates.push_back(dir / "libspillway_mpi.so");
  }
#ifdef SPILLWAY_MPI_MODULE_DEFAULT
  if (!(lib && *lib)) candidates.emplace_back(SPILLWAY_MPI_MODULE_DEFAULT);
#endif
  std::string errors;
  void* handle = nullptr;
  for (const auto& c : candidates) {
    if (!std::filesystem::exists(c)) {
      if (lib && *lib) errors += " " + c.string() + " does not exist;";
      continue;
    }
    // RTLD_GLOBAL: Open MPI loads its own components, which need libmpi's symbols.
    handle = dlopen(c.c_str(), RTLD_NOW | RTLD_GLOBAL);
    if (handle) break;
    errors += std::string(" ") + dlerror() + ";";
  }
  if (!handle)
    throw std::runtime_error(
        "started by an MPI launcher with " + std::to_string(ranks) +
        " ranks, but the MPI support (libspillway_mpi.so) could not be loaded" +
        (errors.empty() ? std::string(" (this build has none: configure with MPI installed, e.g. libopenmpi-dev)") : ":" + errors) +
        "; run without mpirun/srun for one process, or set SPILLWAY_MPI_LIB to the module");
  auto start = reinterpret_cast<StartFn>(dlsym(handle, "spillway_mpi_start"));
  g_stop = reinterpret_cast<StopFn>(dlsym(handle, "spillway_mpi_stop"));
  if (!start || !g_stop) throw std::runtime_error("libspillway_mpi.so lacks spillway_mpi_start/stop: rebuild it");
  std::string why;
  g_comm = start(argc, argv, &why);
  if (!g_comm) throw std::runtime_error("could not start MPI: " + why);
}

void stop_distributed() {
  if (g_comm && g_stop) g_stop(g_comm);
  g_comm = nullptr;
}

Communicator* communicator() { return g_comm; }
int this_rank() { return g_comm ? g_comm->rank() : 0; }
std::string rank_prefix() {
  return g_comm && g_comm->size() > 1
             ? "rank " + std::to_string(g_comm->rank()) + " of " + std::to_string(g_comm->size()) + ": "
             : std::string();
}

}  // namespace spillway::cli
