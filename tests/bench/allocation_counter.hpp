#pragma once
// Counts every heap allocation of the process (the global operator new is replaced in
// allocation_counter.cpp), so that a benchmark can report how many a frame costs in the
// steady state. Linked into benchmarks only, never into the daemon.
#include <cstdint>

namespace ostd::bench {

uint64_t allocations_so_far();

}  // namespace ostd::bench
