// Counts every allocation of the process while armed: global operator new (all forms) and, in
// builds without a sanitizer, glibc's malloc, calloc and realloc (interposed, forwarding to
// __libc_*). In the spirit of Drake's LimitMalloc. Link tests/common/alloc_counter.cpp into a
// test binary to use it; it replaces the global allocation functions of that binary.
#pragma once

#include <cstdint>

namespace ilcan::test {

//! Allocations counted so far (while armed), every thread.
std::uint64_t allocations_so_far() noexcept;
//! Arms (true) or disarms the counter.
void count_allocations(bool on) noexcept;
//! True when malloc/calloc/realloc are counted too (not under a sanitizer).
bool counts_malloc() noexcept;

//! Counts the allocations between construction and destruction.
class LimitAlloc {
 public:
  LimitAlloc() noexcept : start_(allocations_so_far()) { count_allocations(true); }
  ~LimitAlloc() { count_allocations(false); }
  LimitAlloc(const LimitAlloc&) = delete;
  LimitAlloc& operator=(const LimitAlloc&) = delete;
  [[nodiscard]] std::uint64_t count() const noexcept { return allocations_so_far() - start_; }

 private:
  std::uint64_t start_;
};

}  // namespace ilcan::test
