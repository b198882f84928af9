// Distributed runs: when the program was started by mpirun or srun with more than one rank,
// it loads its MPI module (libspillway_mpi.so) and every command sees the ranks here.
#pragma once

#include <string>

#include "spillway/communicator.hpp"

namespace spillway::cli {

/// How many ranks the launcher started, from its environment (1 when not launched by one):
/// OMPI_COMM_WORLD_SIZE (Open MPI's mpirun), PMI_SIZE (MPICH, Slurm's PMI2), or
/// SLURM_STEP_NUM_TASKS when PMIX_RANK is set (srun --mpi=pmix). SPILLWAY_MPI=0 ignores them.
int launched_ranks();

/// Starts MPI when launched_ranks() > 1 (throws std::runtime_error saying what to do when the
/// module cannot be loaded); does nothing otherwise.
void start_distributed(int* argc, char*** argv);
/// Ends MPI, if it was started.
void stop_distributed();
/// The ranks, or null in a one-process run.
Communicator* communicator();
/// 0 in a one-process run.
int this_rank();
/// "rank 1 of 3: " in a distributed run, "" otherwise.
std::string rank_prefix();

}  // namespace spillway::cli
