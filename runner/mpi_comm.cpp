// MPI support of the `spillway` program, as a module it loads (dlopen) only when it was
// started by mpirun or srun with more than one rank: the program itself does not link MPI,
// so it runs where no MPI is installed. Built when CMake finds MPI (find_package(MPI)).
// Only the C API: the deprecated C++ bindings would need libmpi_cxx.
#define OMPI_SKIP_MPICXX 1
#define MPICH_SKIP_MPICXX 1
#include <mpi.h>

#include <cstdint>
#include <limits>
#include <stdexcept>
#include <string>
#include <vector>

#include "spillway/communicator.hpp"

namespace {

class MpiCommunicator final : public spillway::Communicator {
 public:
  MpiCommunicator() {
    MPI_Comm_rank(MPI_COMM_WORLD, &rank_);
    MPI_Comm_size(MPI_COMM_WORLD, &size_);
  }
  int rank() const override { return rank_; }
  int size() const override { return size_; }

  std::vector<std::string> allgather(const std::string& mine) override {
    if (mine.size() > static_cast<std::size_t>(std::numeric_limits<int>::max()))
      throw std::runtime_error("a message between ranks is larger than 2 GiB");
    int len = static_cast<int>(mine.size());
    std::vector<int> lens(static_cast<std::size_t>(size_));
    MPI_Allgather(&len, 1, MPI_INT, lens.data(), 1, MPI_INT, MPI_COMM_WORLD);
    std::vector<int> displs(lens.size());
    std::int64_t total = 0;
    for (std::size_t r = 0; r < lens.size(); ++r) {
      displs[r] = static_cast<int>(total);
      total += lens[r];
    }
    if (total > std::numeric_limits<int>::max()) throw std::runtime_error("the ranks' messages add up to more than 2 GiB");
    std::string all(static_cast<std::size_t>(total), '\0');
    MPI_Allgatherv(mine.data(), len, MPI_CHAR, all.data(), lens.data(), displs.data(), MPI_CHAR, MPI_COMM_WORLD);
    std::vector<std::string> out;
    for (std::size_t r = 0; r < lens.size(); ++r)
      out.push_back(all.substr(static_cast<std::size_t>(displs[r]), static_cast<std::size_t>(lens[r])));
    return out;
  }

  std::string describe() const override {
    char version[MPI_MAX_LIBRARY_VERSION_STRING];
    int len = 0;
    MPI_Get_library_version(version, &len);
    std::string v(version, static_cast<std::size_t>(len));
    if (auto nl = v.find_first_of(",\n"); nl != std::string::npos) v.resize(nl);
    return v + ", " + std::to_string(size_) + " ranks";
  }

  [[noreturn]] void abort(int code) override {
    MPI_Abort(MPI_COMM_WORLD, code);
    std::_Exit(code);
  }

 private:
  int rank_ = 0, size_ = 1;
};

}  // namespace

extern "C" {

/// Starts MPI and returns this process's view of the ranks (null, with `error` set, on failure).
__attribute__((visibility("default"))) spillway::Communicator* spillway_mpi_start(int* argc, char*** argv,
                                                                                 std::string* error) {
  int provided = 0;
  if (MPI_Init_thread(argc, argv, MPI_THREAD_SERIALIZED, &provided) != MPI_SUCCESS) {
    if (error) *error = "MPI_Init_thread failed";
    return nullptr;
  }
  return new MpiCommunicator();
}

/// Ends MPI; `comm` is deleted.
__attribute__((visibility("default"))) void spillway_mpi_stop(spillway::Communicator* comm) {
  delete comm;
  MPI_Finalize();
}
}
