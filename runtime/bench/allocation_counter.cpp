// The replaced global operator new/delete behind AllocationCount. Start-up (YAML,
// session load) happens outside any scope, so only the measured region is counted.
#include "allocation_counter.hpp"

#include <execinfo.h>
#include <link.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <cstdint>
#include <cstdlib>
#include <cstring>
#include <new>

namespace {
std::atomic<int> g_open_scopes{0};
std::atomic<long> g_allocations{0};
std::atomic<long> g_ort_allocations{0};
std::atomic<long> g_our_allocations{0};
std::atomic<bool> g_attribute{false};

// Where libonnxruntime's code lies (its executable segments), found once.
constexpr int kMaxRanges = 8;
uintptr_t g_ort_begin[kMaxRanges], g_ort_end[kMaxRanges];
int g_ort_ranges = 0;

// The first few stacks of our allocations, raw addresses (no allocation while counting).
constexpr int kKeptStacks = 8, kStackDepth = 48;
void* g_stacks[kKeptStacks][kStackDepth];
int g_stack_depth[kKeptStacks];
std::atomic<int> g_kept{0};

thread_local bool t_walking = false;  // the unwinder's own allocations are not classified

bool in_ort(void* address) {
  const uintptr_t a = reinterpret_cast<uintptr_t>(address);
  for (int i = 0; i < g_ort_ranges; ++i) {
    if (a >= g_ort_begin[i] && a < g_ort_end[i]) return true;
  }
  return false;
}

void classify() {
  if (t_walking) return;
  t_walking = true;
  void* frames[kStackDepth];
  const int depth = backtrace(frames, kStackDepth);
  bool ort = false;
  for (int i = 1; i < depth && !ort; ++i) ort = in_ort(frames[i]);
  if (ort) {
    g_ort_allocations.fetch_add(1, std::memory_order_relaxed);
  } else {
    g_our_allocations.fetch_add(1, std::memory_order_relaxed);
    const int slot = g_kept.fetch_add(1);
    if (slot < kKeptStacks) {
      std::memcpy(g_stacks[slot], frames, sizeof(void*) * depth);
      g_stack_depth[slot] = depth;
    }
  }
  t_walking = false;
}

void note_allocation() {
  if (g_open_scopes.load(std::memory_order_relaxed) > 0) {
    g_allocations.fetch_add(1, std::memory_order_relaxed);
    if (g_attribute.load(std::memory_order_relaxed)) classify();
  }
}
void* counted_alloc(std::size_t size) {
  note_allocation();
  if (void* p = std::malloc(size == 0 ? 1 : size)) return p;
  throw std::bad_alloc();
}
void* counted_aligned_alloc(std::size_t size, std::align_val_t align) {
  note_allocation();
  const std::size_t a = static_cast<std::size_t>(align);
  // aligned_alloc wants a size that is a multiple of the alignment
  if (void* p = std::aligned_alloc(a, (size + a - 1) / a * a)) return p;
  throw std::bad_alloc();
}

int find_ort(struct dl_phdr_info* info, size_t, void*) {
  if (!info->dlpi_name || !std::strstr(info->dlpi_name, "libonnxruntime")) return 0;
  for (int i = 0; i < info->dlpi_phnum && g_ort_ranges < kMaxRanges; ++i) {
    const ElfW(Phdr)& ph = info->dlpi_phdr[i];
    if (ph.p_type != PT_LOAD || !(ph.p_flags & PF_X)) continue;
    g_ort_begin[g_ort_ranges] = info->dlpi_addr + ph.p_vaddr;
    g_ort_end[g_ort_ranges] = info->dlpi_addr + ph.p_vaddr + ph.p_memsz;
    ++g_ort_ranges;
  }
  return 1;
}
}  // namespace

namespace handoff::bench {
AllocationCount::AllocationCount()
    : start_(g_allocations.load()), start_ort_(g_ort_allocations.load()), start_ours_(g_our_allocations.load()) {
  g_open_scopes.fetch_add(1);
}
AllocationCount::~AllocationCount() { g_open_scopes.fetch_sub(1); }
long AllocationCount::count() const { return g_allocations.load() - start_; }
long AllocationCount::ort() const { return g_ort_allocations.load() - start_ort_; }
long AllocationCount::ours() const { return g_our_allocations.load() - start_ours_; }

bool set_attribution(bool on) {
  if (on && g_ort_ranges == 0) {
    dl_iterate_phdr(find_ort, nullptr);
    void* warm[4];
    backtrace(warm, 4);  // the first call loads the unwinder (and allocates): not while counting
  }
  g_attribute.store(on);
  return g_ort_ranges > 0;
}

int print_our_allocation_stacks(std::FILE* out) {
  const int kept = std::min(g_kept.load(), kKeptStacks);
  std::fflush(out);
  for (int s = 0; s < kept; ++s) {
    std::fprintf(out, "  allocation of ours #%d:\n", s + 1);
    std::fflush(out);
    backtrace_symbols_fd(g_stacks[s], g_stack_depth[s], fileno(out));
  }
  return kept;
}

void clear_our_allocation_stacks() { g_kept.store(0); }
}  // namespace handoff::bench

void* operator new(std::size_t size) { return counted_alloc(size); }
void* operator new[](std::size_t size) { return counted_alloc(size); }
void* operator new(std::size_t size, const std::nothrow_t&) noexcept {
  try { return counted_alloc(size); } catch (...) { return nullptr; }
}
void* operator new[](std::size_t size, const std::nothrow_t&) noexcept {
  try { return counted_alloc(size); } catch (...) { return nullptr; }
}
void* operator new(std::size_t size, std::align_val_t align) { return counted_aligned_alloc(size, align); }
void* operator new[](std::size_t size, std::align_val_t align) { return counted_aligned_alloc(size, align); }
void* operator new(std::size_t size, std::align_val_t align, const std::nothrow_t&) noexcept {
  try { return counted_aligned_alloc(size, align); } catch (...) { return nullptr; }
}
void* operator new[](std::size_t size, std::align_val_t align, const std::nothrow_t&) noexcept {
  try { return counted_aligned_alloc(size, align); } catch (...) { return nullptr; }
}
void operator delete(void* p) noexcept { std::free(p); }
void operator delete[](void* p) noexcept { std::free(p); }
void operator delete(void* p, std::size_t) noexcept { std::free(p); }
void operator delete[](void* p, std::size_t) noexcept { std::free(p); }
void operator delete(void* p, std::align_val_t) noexcept { std::free(p); }
void operator delete[](void* p, std::align_val_t) noexcept { std::free(p); }
void operator delete(void* p, std::size_t, std::align_val_t) noexcept { std::free(p); }
void operator delete[](void* p, std::size_t, std::align_val_t) noexcept { std::free(p); }
void operator delete(void* p, const std::nothrow_t&) noexcept { std::free(p); }
void operator delete[](void* p, const std::nothrow_t&) noexcept { std::free(p); }
