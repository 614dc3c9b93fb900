// gtest main that also takes --seed and --count for the seeded property tests.
#include <gtest/gtest.h>

#include <cstdlib>
#include <cstring>
#include <iostream>
#include <string>

#include "test_options.hpp"

namespace {
std::uint64_t g_seed = 1;
std::uint64_t g_count = 1000;

std::uint64_t parse_u64(const char* text, const char* what) {
  char* end = nullptr;
  const unsigned long long v = std::strtoull(text, &end, 10);
  if (end == text || *end != '\0') {
    std::cerr << "test options: " << what << " expects an unsigned integer, got '" << text
              << "'\n";
    std::exit(2);
  }
  return v;
}
}  // namespace

namespace ilcan::test {
std::uint64_t seed() noexcept { return g_seed; }
std::uint64_t count() noexcept { return g_count; }
}  // namespace ilcan::test

int main(int argc, char** argv) {
  if (const char* s = std::getenv("ILCAN_TEST_SEED")) g_seed = parse_u64(s, "ILCAN_TEST_SEED");
  if (const char* c = std::getenv("ILCAN_TEST_COUNT")) g_count = parse_u64(c, "ILCAN_TEST_COUNT");
  ::testing::InitGoogleTest(&argc, argv);  // removes the gtest flags
  for (int i = 1; i < argc; ++i) {
    if (std::strncmp(argv[i], "--seed=", 7) == 0) {
      g_seed = parse_u64(argv[i] + 7, "--seed");
    } else if (std::strncmp(argv[i], "--count=", 8) == 0) {
      g_count = parse_u64(argv[i] + 8, "--count");
    } else {
      std::cerr << "test options: unknown argument '" << argv[i]
                << "' (expected --seed=N, --count=N or gtest flags)\n";
      return 2;
    }
  }
  std::cout << "property tests: seed=" << g_seed << " count=" << g_count << '\n';
  return RUN_ALL_TESTS();
}
