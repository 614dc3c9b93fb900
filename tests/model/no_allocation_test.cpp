// The kinematics and dynamics calls allocate nothing once the workspace exists (in the spirit
// of Drake's LimitMalloc), so the simulator and the estimator can call them every sample.
// KDL and Eigen allocate with malloc, not operator new, so this binary's malloc family is
// interposed (glibc: forwarding to __libc_malloc & co.) and counted while a scope is armed.
// Compiled out under sanitizers, which interpose malloc themselves.
#include <gtest/gtest.h>

#include <cstddef>
#include <cstdlib>
#include <kdl/jntarray.hpp>
#include <vector>

#include "ilcan/model/dynamics.hpp"
#include "ilcan/model/kinematics.hpp"
#include "model_test_util.hpp"

#if defined(__SANITIZE_ADDRESS__) || defined(__SANITIZE_THREAD__)
#define ILCAN_MODEL_COUNT_MALLOC 0
#elif defined(__has_feature)
#if __has_feature(address_sanitizer) || __has_feature(thread_sanitizer) || \
    __has_feature(memory_sanitizer)
#define ILCAN_MODEL_COUNT_MALLOC 0
#endif
#endif
#if !defined(ILCAN_MODEL_COUNT_MALLOC) && defined(__GLIBC__)
#define ILCAN_MODEL_COUNT_MALLOC 1
#endif
#ifndef ILCAN_MODEL_COUNT_MALLOC
#define ILCAN_MODEL_COUNT_MALLOC 0
#endif

namespace {
std::size_t g_mallocs = 0;  // single-threaded use only
bool g_armed = false;
}  // namespace

#if ILCAN_MODEL_COUNT_MALLOC
// glibc's own entry points (reserved names by design).
// NOLINTBEGIN(bugprone-reserved-identifier)
extern "C" {
void* __libc_malloc(std::size_t n);
void* __libc_calloc(std::size_t n, std::size_t size);
void* __libc_realloc(void* p, std::size_t n);
void* __libc_memalign(std::size_t align, std::size_t n);
void __libc_free(void* p);
// NOLINTEND(bugprone-reserved-identifier)

void* malloc(std::size_t n) noexcept {
  if (g_armed) ++g_mallocs;
  return __libc_malloc(n);
}
void* calloc(std::size_t n, std::size_t size) noexcept {
  if (g_armed) ++g_mallocs;
  return __libc_calloc(n, size);
}
void* realloc(void* p, std::size_t n) noexcept {
  if (g_armed) ++g_mallocs;
  return __libc_realloc(p, n);
}
void free(void* p) noexcept { __libc_free(p); }
int posix_memalign(void** p, std::size_t align, std::size_t n) noexcept {
  if (g_armed) ++g_mallocs;
  *p = __libc_memalign(align, n);
  return *p != nullptr ? 0 : 12;  // ENOMEM
}
void* aligned_alloc(std::size_t align, std::size_t n) noexcept {
  if (g_armed) ++g_mallocs;
  return __libc_memalign(align, n);
}
}  // extern "C"
#endif

namespace ilcan::model {
namespace {

//! Counts malloc-family calls between construction and destruction.
class LimitMalloc {
 public:
  LimitMalloc() noexcept : start_(g_mallocs) { g_armed = true; }
  ~LimitMalloc() { g_armed = false; }
  LimitMalloc(const LimitMalloc&) = delete;
  LimitMalloc& operator=(const LimitMalloc&) = delete;
  [[nodiscard]] std::size_t count() const noexcept { return g_mallocs - start_; }

 private:
  std::size_t start_;
};

TEST(NoAllocation, TheCounterSeesAllocations) {
  if (!ILCAN_MODEL_COUNT_MALLOC) GTEST_SKIP() << "malloc is interposed by a sanitizer";
  std::size_t n = 0;
  {
    const LimitMalloc scope;
    KDL::JntArray a(16);  // constructed inside libkdl: the compiler cannot elide it
    a(3) = 1;
    n = scope.count();
    EXPECT_EQ(a(3), 1.0);
  }
  EXPECT_GE(n, 1U);
}

TEST(NoAllocation, KinematicsAndDynamicsAfterConfigure) {
  if (!ILCAN_MODEL_COUNT_MALLOC) GTEST_SKIP() << "malloc is interposed by a sanitizer";
  const RobotModel& m = testing::m16ib20();
  ModelWorkspace ws(m);
  auto g = testing::rng(70);
  std::vector<JointVector> q;
  std::vector<JointVector> qd;
  for (std::uint64_t c = 0; c < testing::cases(); ++c) {
    q.push_back(testing::random_q(m, g));
    qd.push_back(testing::random_vec(g, 2.0));
  }
  double sink = 0;
  std::size_t mallocs = 0;
  {
    const LimitMalloc scope;
    for (std::size_t c = 0; c < q.size(); ++c) {
      sink += pose_WE(m, ws, q[c]).translation().x() + pose_WS(m, ws, q[c]).translation().y();
      sink += pose_WL(m, ws, q[c], 2).translation().z();
      sink += jacobian_WE(m, ws, q[c])(0, 0) + jacobian_WS(m, ws, q[c])(1, 1);
      sink +=
          jacobian_dot_qdot_WE(m, ws, q[c], qd[c])(2) + jacobian_dot_qdot_WS(m, ws, q[c], qd[c])(0);
      sink += imu_kinematics(m, ws, q[c], qd[c]).v_WS.x();
      sink += acceleration_WS(m, ws, q[c], qd[c], qd[c]).x();
      sink += specific_force_S(m, ws, q[c], qd[c], qd[c]).z() +
              angular_velocity_S(m, ws, q[c], qd[c]).x();
      sink += mass_matrix(m, ws, q[c])(0, 0) + coriolis_torque(m, ws, q[c], qd[c])(1);
      sink += gravity_torque(m, ws, q[c])(1) + inverse_dynamics(m, ws, q[c], qd[c], qd[c])(2);
      sink += forward_dynamics(m, ws, q[c], qd[c], qd[c])(3);
    }
    mallocs = scope.count();
  }
  EXPECT_EQ(mallocs, 0U) << "over " << q.size() << " postures";
  EXPECT_TRUE(std::isfinite(sink));
}

}  // namespace
}  // namespace ilcan::model
