// Counts heap allocations (every form of global operator new) made while an
// AllocationCount is alive. Link allocation_counter.cpp into a binary to replace its
// global operator new/delete; the library itself never does, so Python and the
// runtime keep the system allocator. Used by handoff-bench and the allocation tests.
//
// With attribution on, each counted allocation is also classified by its call stack:
// ONNX Runtime's when a frame of libonnxruntime is on it (Session::Run's own
// bookkeeping, which no session option removes), ours otherwise (our code, or the
// standard library on its behalf). The stack walk costs microseconds per allocation,
// so attribution is for allocation passes, not timed ones.
#pragma once

#include <cstdio>

namespace handoff::bench {

class AllocationCount {
 public:
  AllocationCount();    // counting on (scopes nest)
  ~AllocationCount();   // counting off when the last scope ends
  AllocationCount(const AllocationCount&) = delete;
  AllocationCount& operator=(const AllocationCount&) = delete;
  // Allocations made since this scope began.
  long count() const;
  // Of those, made while attribution was on: inside ONNX Runtime / everything else.
  long ort() const;
  long ours() const;

 private:
  long start_, start_ort_, start_ours_;
};

// Turns attribution on or off (off by default). Turning it on finds libonnxruntime in
// the process (load a session first) and warms the unwinder; returns false when
// libonnxruntime is not loaded, and then every allocation counts as ours.
bool set_attribution(bool on);

// Writes the call stacks of the first few allocations attributed to us (since the last
// clear) to `out`, symbolized; returns how many were kept.
int print_our_allocation_stacks(std::FILE* out);
void clear_our_allocation_stacks();

}  // namespace handoff::bench
