// Options every ilcan test binary takes from its command line (see test_main.cpp):
//   --seed=N   seed of the property tests (default: ILCAN_TEST_SEED or 1)
//   --count=N  cases per property test (default: ILCAN_TEST_COUNT or 1000)
#pragma once

#include <cstdint>

namespace ilcan::test {
[[nodiscard]] std::uint64_t seed() noexcept;   //!< seed of the property tests
[[nodiscard]] std::uint64_t count() noexcept;  //!< number of cases per property test
}  // namespace ilcan::test
