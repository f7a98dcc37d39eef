// Counts heap allocations (every form of global operator new) made while an
// AllocationCount is alive. Link allocation_counter.cpp into a binary to replace its
// global operator new/delete; the library itself never does, so Python and the
// runtime keep the system allocator. Used by handoff-bench and the allocation tests.
#pragma once

namespace handoff::bench {

class AllocationCount {
 public:
  AllocationCount();    // counting on (scopes nest)
  ~AllocationCount();   // counting off when the last scope ends
  AllocationCount(const AllocationCount&) = delete;
  AllocationCount& operator=(const AllocationCount&) = delete;
  // Allocations made since this scope began.
  long count() const;

 private:
  long start_;
};

}  // namespace handoff::bench
