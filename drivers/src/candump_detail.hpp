// Internals shared by the candump reader and writer sources (not installed).
#pragma once

#include <sys/mman.h>

#include <cstddef>
#include <cstdint>
#include <cstring>
#include <string>

namespace ilcan::drivers::detail {

//! Asks for transparent huge pages on the 2 MiB-aligned interior of a large fresh buffer.
//! Its first-touch page faults cost more than filling it: a 4 KiB fault takes 1..9 us here,
//! for 40 log entries or 4 KiB of text; huge pages cut their number 512-fold. A hint: when
//! the kernel refuses, nothing changes.
inline void advise_huge_pages(void* data, std::size_t bytes) noexcept {
  constexpr std::uintptr_t kHuge = std::uintptr_t{2} << 20U;
  if (bytes < 2 * kHuge) return;
  const auto begin = reinterpret_cast<std::uintptr_t>(data);
  const std::uintptr_t first = (begin + kHuge - 1) & ~(kHuge - 1);
  const std::uintptr_t last = (begin + bytes) & ~(kHuge - 1);
  if (last > first) ::madvise(reinterpret_cast<void*>(first), last - first, MADV_HUGEPAGE);
}

//! strerror(), thread-safe (the GNU strerror_r).
inline std::string errno_text(int err) {
  char buf[128];
  return ::strerror_r(err, buf, sizeof buf);
}

}  // namespace ilcan::drivers::detail
