// A fixed-capacity single-producer single-consumer lock-free ring (Real-time controller issue):
// the real-time loop pushes (every frame it sends and receives, for the trace), a non-real-time
// thread pops. Full is a [[nodiscard]] false and a counted drop, never a block or an allocation.
#pragma once

#include <atomic>
#include <cstddef>
#include <cstdint>
#include <memory>
#include <span>
#include <stdexcept>
#include <string>
#include <type_traits>

namespace ilcan::rt {

//! Lock-free SPSC ring of T with a power-of-two capacity set at construction.
//!
//! One thread may call the producer side (try_push), one other thread the consumer side
//! (try_pop, pop_into); the observers may be called from either. The indices count up without
//! wrapping (64-bit: centuries at any rate) and are masked into the slots. The producer
//! publishes a slot with a release store of the write index that the consumer reads with
//! acquire, and the consumer frees a slot the same way with the read index. Each side keeps a
//! cached copy of the other side's index so the shared cache line is read only when the ring
//! looks full (or empty).
template <typename T>
class SpscRing {
  static_assert(std::is_nothrow_default_constructible_v<T> && std::is_nothrow_copy_assignable_v<T>,
                "slots are default-constructed once and then only copy-assigned, without throwing");

 public:
  //! Allocates the slots (configure time).
  //! @throws std::invalid_argument unless capacity is a power of two ≥ 2.
  explicit SpscRing(std::size_t capacity)
      : capacity_(checked(capacity)), mask_(capacity - 1), slots_(new T[capacity]()) {}

  SpscRing(const SpscRing&) = delete;
  SpscRing& operator=(const SpscRing&) = delete;

  //! Producer: copies v into the ring. False when full; the drop is counted (dropped()).
  [[nodiscard]] bool try_push(const T& v) noexcept {
    const std::uint64_t w = p_.write.load(std::memory_order_relaxed);
    if (w - p_.read_cache == capacity_) {
      p_.read_cache = c_.read.load(std::memory_order_acquire);
      if (w - p_.read_cache == capacity_) {
        // Only the producer writes the counter: a plain increment, published relaxed.
        p_.dropped.store(p_.dropped.load(std::memory_order_relaxed) + 1, std::memory_order_relaxed);
        return false;
      }
    }
    slots_[w & mask_] = v;
    p_.write.store(w + 1, std::memory_order_release);
    return true;
  }

  //! Consumer: moves the oldest element into out. False when empty (out untouched).
  [[nodiscard]] bool try_pop(T& out) noexcept {
    const std::uint64_t r = c_.read.load(std::memory_order_relaxed);
    if (r == c_.write_cache) {
      c_.write_cache = p_.write.load(std::memory_order_acquire);
      if (r == c_.write_cache) return false;
    }
    out = slots_[r & mask_];
    c_.read.store(r + 1, std::memory_order_release);
    return true;
  }

  //! Consumer: pops up to out.size() elements in order; returns how many.
  [[nodiscard]] std::size_t pop_into(std::span<T> out) noexcept {
    const std::uint64_t r = c_.read.load(std::memory_order_relaxed);
    if (c_.write_cache - r < out.size()) c_.write_cache = p_.write.load(std::memory_order_acquire);
    const std::uint64_t avail = c_.write_cache - r;
    const std::size_t n = avail < out.size() ? static_cast<std::size_t>(avail) : out.size();
    for (std::size_t i = 0; i < n; ++i) out[i] = slots_[(r + i) & mask_];
    if (n > 0) c_.read.store(r + n, std::memory_order_release);
    return n;
  }

  [[nodiscard]] std::size_t capacity() const noexcept {
    return static_cast<std::size_t>(capacity_);
  }
  //! Elements in the ring; exact from either side when the other side is idle, else a
  //! snapshot.
  [[nodiscard]] std::size_t size_approx() const noexcept {
    const std::uint64_t r = c_.read.load(std::memory_order_acquire);
    const std::uint64_t w = p_.write.load(std::memory_order_acquire);
    return static_cast<std::size_t>(w >= r ? w - r : 0);
  }
  [[nodiscard]] bool empty_approx() const noexcept { return size_approx() == 0; }
  //! Elements pushed so far (accepted ones).
  [[nodiscard]] std::uint64_t pushed() const noexcept {
    return p_.write.load(std::memory_order_acquire);
  }
  //! try_push calls refused because the ring was full.
  [[nodiscard]] std::uint64_t dropped() const noexcept {
    return p_.dropped.load(std::memory_order_relaxed);
  }

 private:
  static constexpr std::size_t kCacheLine = 64;  //!< [bytes] x86-64 and most ARMv8

  static std::size_t checked(std::size_t capacity) {
    if (capacity < 2 || (capacity & (capacity - 1)) != 0) {
      throw std::invalid_argument(
          "SpscRing: expected a capacity that is a power of two >= 2, found " +
          std::to_string(capacity));
    }
    return capacity;
  }

  //! Written by the producer (and the read cache only read by it).
  struct alignas(kCacheLine) ProducerSide {
    std::atomic<std::uint64_t> write{0};    //!< next slot to write
    std::atomic<std::uint64_t> dropped{0};  //!< refused pushes
    std::uint64_t read_cache = 0;           //!< last seen consumer index
  };
  //! Written by the consumer.
  struct alignas(kCacheLine) ConsumerSide {
    std::atomic<std::uint64_t> read{0};  //!< next slot to read
    std::uint64_t write_cache = 0;       //!< last seen producer index
  };

  const std::uint64_t capacity_;
  const std::uint64_t mask_;
  const std::unique_ptr<T[]> slots_;
  ProducerSide p_;
  ConsumerSide c_;
};

}  // namespace ilcan::rt
