// The processes of a distributed run, as the engine sees them. core/ knows nothing
// of MPI: the `spillway` program loads an implementation (runner/mpi_comm.cpp, built
// only when MPI is found) when it is started by mpirun or srun with more than one rank.
//
// Every call is collective: all ranks make the same calls in the same order.
#pragma once

#include <string>
#include <vector>

namespace spillway {

class Communicator {
 public:
  virtual ~Communicator() = default;
  virtual int rank() const = 0;
  virtual int size() const = 0;
  /// Every rank's `mine`, in rank order, on every rank (a barrier as well).
  virtual std::vector<std::string> allgather(const std::string& mine) = 0;
  /// For messages: e.g. "Open MPI v4.1.4, 3 ranks".
  virtual std::string describe() const = 0;
  /// Stops every rank at once (after this rank failed and said why), exiting with `code`.
  [[noreturn]] virtual void abort(int code) = 0;
};

/// Frames [first, last] split into `size` contiguous blocks whose lengths differ by at most
/// one; block `rank` (empty when first > last on return).
struct FrameBlock {
  long long first = 0, last = -1;
  bool empty() const { return last < first; }
};
inline FrameBlock frame_block(long long first, long long last, int rank, int size) {
  const long long n = last - first + 1, base = n / size, extra = n % size;
  const long long begin = first + rank * base + (rank < extra ? rank : extra);
  const long long count = base + (rank < extra ? 1 : 0);
  return FrameBlock{begin, begin + count - 1};
}

}  // namespace spillway
