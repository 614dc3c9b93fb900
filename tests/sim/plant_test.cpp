// The elastic-joint plant of eq. (1) against oracles: energy balance without dissipation, the
// static equilibrium it is wound into, the per-joint resonance of eq. (3)/(5), the seeded
// mismatch, drive torque saturation, the step size against the highest mode, and no allocation
// on the cyclic path. KDL and Eigen allocate with malloc, so this file interposes the glibc
// malloc family (counting only while armed; not under sanitizers, which interpose it too).
#include "ilcan/sim/plant.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdint>
#include <cstdlib>
#include <iostream>
#include <numbers>
#include <random>
#include <string>
#include <vector>

#include "ilcan/config/robot_config.hpp"
#include "ilcan/model/dynamics.hpp"
#include "ilcan/model/elastic_joint.hpp"
#include "ilcan/model/kinematics.hpp"
#include "ilcan/model/robot_model.hpp"
#include "test_options.hpp"

#if defined(__SANITIZE_ADDRESS__) || defined(__SANITIZE_THREAD__)
#define ILCAN_PLANT_COUNT_MALLOC 0
#elif defined(__has_feature)
#if __has_feature(address_sanitizer) || __has_feature(thread_sanitizer) || \
    __has_feature(memory_sanitizer)
#define ILCAN_PLANT_COUNT_MALLOC 0
#endif
#endif
#if !defined(ILCAN_PLANT_COUNT_MALLOC) && defined(__GLIBC__)
#define ILCAN_PLANT_COUNT_MALLOC 1
#endif
#ifndef ILCAN_PLANT_COUNT_MALLOC
#define ILCAN_PLANT_COUNT_MALLOC 0
#endif

namespace {
std::size_t g_plant_mallocs = 0;  // single-threaded use only
bool g_plant_armed = false;
}  // namespace

#if ILCAN_PLANT_COUNT_MALLOC
// NOLINTBEGIN(bugprone-reserved-identifier)
extern "C" {
void* __libc_malloc(std::size_t n);
void* __libc_calloc(std::size_t n, std::size_t size);
void* __libc_realloc(void* p, std::size_t n);
void* __libc_memalign(std::size_t align, std::size_t n);
void __libc_free(void* p);

void* malloc(std::size_t n) noexcept {
  if (g_plant_armed) ++g_plant_mallocs;
  return __libc_malloc(n);
}
void* calloc(std::size_t n, std::size_t size) noexcept {
  if (g_plant_armed) ++g_plant_mallocs;
  return __libc_calloc(n, size);
}
void* realloc(void* p, std::size_t n) noexcept {
  if (g_plant_armed) ++g_plant_mallocs;
  return __libc_realloc(p, n);
}
void free(void* p) noexcept { __libc_free(p); }
int posix_memalign(void** p, std::size_t align, std::size_t n) noexcept {
  if (g_plant_armed) ++g_plant_mallocs;
  *p = __libc_memalign(align, n);
  return *p != nullptr ? 0 : 12;  // ENOMEM
}
void* aligned_alloc(std::size_t align, std::size_t n) noexcept {
  if (g_plant_armed) ++g_plant_mallocs;
  return __libc_memalign(align, n);
}
}  // extern "C"
// NOLINTEND(bugprone-reserved-identifier)
#endif

namespace ilcan::sim {
namespace {

using model::Vector6;

const config::RobotConfig& cfg() {
  static const config::RobotConfig c =
      config::load_robot_config(std::string(ILCAN_SOURCE_DIR) + "/config/default.yaml");
  return c;
}

const model::RobotModel& robot() {
  static const model::RobotModel m = model::RobotModel::from_config(cfg());
  return m;
}

std::mt19937_64 rng(std::uint64_t salt) {
  return std::mt19937_64(ilcan::test::seed() * 0x9E3779B97F4A7C15ULL + salt);
}

double uniform(std::mt19937_64& g, double lo, double hi) {
  return std::uniform_real_distribution<double>(lo, hi)(g);
}

//! A posture well inside the limits (finite limits shrunk by 20 %, infinite ones as ±π).
JointVector random_q(std::mt19937_64& g) {
  JointVector q;
  for (int j = 0; j < kJoints; ++j) {
    const auto& lim = robot().limits()[static_cast<std::size_t>(j)];
    const double lo = std::isfinite(lim.lower) ? lim.lower : -std::numbers::pi;
    const double hi = std::isfinite(lim.upper) ? lim.upper : std::numbers::pi;
    const double mid = 0.5 * (lo + hi);
    const double half = 0.4 * (hi - lo);
    q(j) = uniform(g, mid - half, mid + half);
  }
  return q;
}

//! The home posture of the configuration's load inertias: [0, 0, 0, 0, -90 deg, 0].
JointVector home() {
  JointVector q = JointVector::Zero();
  q(4) = -std::numbers::pi / 2;
  return q;
}

PlantParams conservative(PlantParams p) {
  p.joint_damping.setZero();
  p.load_damping.setZero();
  p.motor_damping.setZero();
  p.load_coulomb.setZero();
  p.motor_coulomb.setZero();
  return p;
}

TEST(Plant, EnergyIsConservedWithoutDampingAndFriction) {
  auto g = rng(1);
  for (int c = 0; c < 2; ++c) {
    PlantParams p = conservative(nominal_params(cfg()));
    if (c == 1) p.payload_kg = 12.0;  // the payload's kinetic and potential terms too
    ElasticPlant plant(robot(), p);
    PlantState s;
    s.q_l = random_q(g);
    for (int j = 0; j < kJoints; ++j) {
      s.qd_l(j) = uniform(g, -0.5, 0.5);
      // Springs stretched by up to 2 mrad, motors spinning.
      s.q_m(j) = p.gear_ratio(j) * (s.q_l(j) + uniform(g, -2e-3, 2e-3));
      s.qd_m(j) = p.gear_ratio(j) * (s.qd_l(j) + uniform(g, -0.05, 0.05));
    }
    plant.set_state(s);  // u = 0: gravity does work, nothing dissipates
    const double E0 = plant.energy_J();
    model::ModelWorkspace ws(robot());
    double worst = 0;
    double scale = 0;  // largest kinetic energy: what gravity and springs exchange
    for (int k = 0; k < 2000; ++k) {
      plant.step(1e-3);
      const PlantState& x = plant.state();
      const model::Vector3d v_E = model::jacobian_WE(robot(), ws, x.q_l).topRows<3>() * x.qd_l;
      const double T = 0.5 * x.qd_l.dot(model::mass_matrix(robot(), ws, x.q_l) * x.qd_l) +
                       0.5 * p.motor_inertia.dot(x.qd_m.cwiseAbs2()) +
                       0.5 * p.payload_kg * v_E.squaredNorm();
      scale = std::max(scale, T);
      worst = std::max(worst, std::abs(plant.energy_J() - E0));
    }
    EXPECT_LT(worst / scale, 1e-9) << "case " << c << ": |E - E0| up to " << worst
                                   << " J, kinetic energy up to " << scale << " J";
    std::cout << "[ energy   ] case " << c << ": |E - E0| <= " << worst << " J over 2 s, "
              << worst / scale << " of the peak kinetic energy " << scale << " J\n";
  }
}

TEST(Plant, HoldsStillInTheEquilibriumItIsWoundInto) {
  auto g = rng(2);
  for (int c = 0; c < 4; ++c) {
    const PlantParams p =
        c % 2 == 0 ? nominal_params(cfg())
                   : true_params(cfg(), ilcan::test::seed() + static_cast<std::uint64_t>(c), 1.0);
    ElasticPlant plant(robot(), p);
    const JointVector q0 = random_q(g);
    plant.set_equilibrium(q0);
    const JointVector qm0 = plant.state().q_m;
    // The hold torque G/N is within the limits, so it is applied as commanded.
    ASSERT_TRUE(plant.drive_torque().cwiseAbs().maxCoeff() < p.torque_limit.minCoeff() * 10);
    for (int k = 0; k < 1000; ++k) plant.step(1e-3);
    const PlantState& x = plant.state();
    EXPECT_LT((x.q_l - q0).cwiseAbs().maxCoeff(), 1e-9) << "case " << c;
    EXPECT_LT((x.q_m - qm0).cwiseAbs().maxCoeff(), 1e-7) << "case " << c;
    EXPECT_LT(x.qd_l.cwiseAbs().maxCoeff(), 1e-8) << "case " << c;
    EXPECT_LT(plant.load_acceleration().cwiseAbs().maxCoeff(), 1e-6) << "case " << c;
    // The springs carry gravity: τ_J = G(q0) (plus the payload's share).
    EXPECT_NEAR(plant.imu_specific_force_S().norm(), model::kStandardGravity, 1e-6);
    EXPECT_LT(plant.imu_angular_velocity_S().norm(), 1e-8);
  }
}

TEST(Plant, EachJointRingsAtItsResonance) {
  // At the posture the configuration's load inertias come from, with gravity and dissipation
  // off, a stretched spring released from rest: the rigid mode stays still (zero momentum), the
  // stretch θ_m/N − q_l rings at the resonance √(K_J (1/M_n + 1/(N² M_m))) of eq. (3)/(5).
  // The other joints are locked: motors 10^6 times heavier (they do not move) and springs 100
  // times stiffer (their own modes 10 times higher, so they follow the coupling through the
  // off-diagonals of M(q) with ~1 % of the static deflection).
  const auto joints = model::elastic_joints(cfg());
  PlantParams p = conservative(nominal_params(cfg()));
  p.gravity = false;
  for (int j = 0; j < kJoints; ++j) {
    PlantParams locked = p;
    for (int o = 0; o < kJoints; ++o) {
      if (o == j) continue;
      locked.motor_inertia(o) *= 1e6;
      locked.stiffness(o) *= 100.0;
    }
    ElasticPlant plant(robot(), locked);
    PlantState s;
    s.q_l = home();
    s.q_m = p.gear_ratio.cwiseProduct(s.q_l);
    s.q_m(j) += p.gear_ratio(j) * 1e-3;  // 1 mrad stretch, load side
    plant.set_state(s);
    const double f_expected = joints[static_cast<std::size_t>(j)].resonance_hz();
    const double dt = 1e-4;
    const int n = static_cast<int>(std::lround(1.0 / dt));  // 1 s: ≥ 14 periods
    std::vector<double> crossings;
    double prev = 1e-3;
    for (int k = 1; k <= n; ++k) {
      plant.step(dt);
      const PlantState& x = plant.state();
      const double stretch = x.q_m(j) / p.gear_ratio(j) - x.q_l(j);
      if ((prev > 0) != (stretch > 0)) {
        // Linear interpolation of the crossing time.
        crossings.push_back((k - 1 + prev / (prev - stretch)) * dt);
      }
      prev = stretch;
    }
    ASSERT_GE(crossings.size(), 10U) << "joint " << j + 1;
    const double half_periods = static_cast<double>(crossings.size() - 1);
    const double f = half_periods / (2.0 * (crossings.back() - crossings.front()));
    std::cout << "[ resonance] joint " << j + 1 << ": " << f << " Hz, eq. (3) " << f_expected
              << " Hz\n";
    EXPECT_NEAR(f / f_expected, 1.0, 0.03)
        << "joint " << j + 1 << ": " << f << " Hz, eq. (3) says " << f_expected << " Hz";
  }
}

TEST(Plant, MismatchIsSeededAndBounded) {
  const PlantParams nom = nominal_params(cfg());
  const auto same = [](const PlantParams& a, const PlantParams& b) {
    return a.stiffness == b.stiffness && a.joint_damping == b.joint_damping &&
           a.load_damping == b.load_damping && a.motor_damping == b.motor_damping &&
           a.motor_inertia == b.motor_inertia && a.load_coulomb == b.load_coulomb &&
           a.motor_coulomb == b.motor_coulomb && a.gear_ratio == b.gear_ratio &&
           a.torque_limit == b.torque_limit && a.payload_kg == b.payload_kg;
  };
  EXPECT_TRUE(same(true_params(cfg(), 7, 0.0), nom));
  const std::uint64_t n = std::max<std::uint64_t>(1, ilcan::test::count());
  for (std::uint64_t c = 0; c < n; ++c) {
    const std::uint64_t seed = ilcan::test::seed() * 1000003ULL + c;
    const double scale = 0.5 + static_cast<double>(c % 4) * 0.5;
    const PlantParams a = true_params(cfg(), seed, scale);
    const PlantParams b = true_params(cfg(), seed, scale);
    ASSERT_TRUE(same(a, b)) << "seed " << seed;
    ASSERT_FALSE(same(a, true_params(cfg(), seed + 1, scale))) << "seed " << seed;
    const double r = 1.0 + 0.3 * scale;
    const auto within = [&](const JointVector& v, const JointVector& v0) {
      const JointVector f = v.cwiseQuotient(v0);
      return f.maxCoeff() <= r * (1 + 1e-12) && f.minCoeff() >= (1 - 1e-12) / r;
    };
    ASSERT_TRUE(within(a.stiffness, nom.stiffness));
    ASSERT_TRUE(within(a.joint_damping, nom.joint_damping));
    ASSERT_TRUE(within(a.motor_inertia, nom.motor_inertia));
    ASSERT_TRUE(within(a.load_coulomb, nom.load_coulomb));
    ASSERT_TRUE(within(a.motor_coulomb, nom.motor_coulomb));
    ASSERT_TRUE(a.gear_ratio == nom.gear_ratio && a.torque_limit == nom.torque_limit);
    ASSERT_GE(a.payload_kg, 0.0);
    ASSERT_LT(a.payload_kg, 20.0 * scale);
  }
  EXPECT_THROW((void)true_params(cfg(), 1, -0.1), std::invalid_argument);
}

TEST(Plant, DriveTorqueSaturatesAtTheLimit) {
  const PlantParams p = nominal_params(cfg());
  ElasticPlant over(robot(), p);
  ElasticPlant at(robot(), p);
  over.set_equilibrium(home());
  at.set_equilibrium(home());
  JointVector u_over;
  JointVector u_at;
  for (int j = 0; j < kJoints; ++j) {
    const double sign = j % 2 == 0 ? 1.0 : -1.0;
    u_over(j) = sign * 1e4;
    u_at(j) = sign * p.torque_limit(j);
  }
  over.set_drive_torques(u_over);
  at.set_drive_torques(u_at);
  EXPECT_EQ(over.drive_torque(), u_at);
  for (int k = 0; k < 50; ++k) {
    over.step(1e-3);
    at.step(1e-3);
  }
  EXPECT_EQ(over.state().q_m, at.state().q_m);
  EXPECT_EQ(over.state().q_l, at.state().q_l);
  // And the limit really drives: the motors moved the way the torque pushes.
  const PlantState& x = at.state();
  for (int j = 0; j < kJoints; ++j) EXPECT_GT(x.qd_m(j) * u_at(j), 0.0) << "joint " << j + 1;
}

TEST(Plant, TheSubstepResolvesTheHighestMode) {
  // RK4 is stable for ωh < 2.8 and accurate to ~(ωh)^4; ωh < 0.2 keeps the highest mode of the
  // heaviest true robot (payload 20 kg) well resolved at every posture tried.
  auto g = rng(5);
  const PlantParams p = true_params(cfg(), ilcan::test::seed(), 1.0);
  PlantParams heavy = p;
  heavy.payload_kg = 20.0;
  heavy.stiffness = nominal_params(cfg()).stiffness * 1.3;
  ElasticPlant plant(robot(), heavy);
  double worst = 0;
  for (int c = 0; c < 50; ++c) {
    plant.set_equilibrium(random_q(g));
    worst = std::max(worst, plant.highest_mode_hz());
  }
  const double wh = 2 * std::numbers::pi * worst / heavy.substep_rate_hz;
  std::cout << "[ modes    ] highest mode " << worst << " Hz, omega h = " << wh << "\n";
  EXPECT_LT(wh, 0.2) << "highest mode " << worst << " Hz";
  EXPECT_GT(worst, 10.0);  // sanity: it found the elastic modes
  PlantParams slow = p;
  slow.substep_rate_hz = 4000;
  EXPECT_THROW(ElasticPlant(robot(), slow), std::invalid_argument);
}

TEST(Plant, ExternalForceAtTheTcpIsHeldBySprings) {
  // f_ext pushes on the robot: with the springs wound to τ_J = −J_WEᵀ f and the drives holding
  // u = τ_J/N, eq. (1) is at rest (a sign error in J_WEᵀ f would accelerate it at once).
  PlantParams p = nominal_params(cfg());
  p.gravity = false;
  ElasticPlant plant(robot(), p);
  auto g = rng(6);
  const JointVector q0 = random_q(g);
  Vector6 f;
  for (int i = 0; i < 6; ++i) f(i) = uniform(g, -30.0, 30.0);  // [N], [Nm]
  model::ModelWorkspace ws(robot());
  const JointVector tau_J = -model::jacobian_WE(robot(), ws, q0).transpose() * f;
  PlantState s;
  s.q_l = q0;
  s.q_m = p.gear_ratio.cwiseProduct(q0 + tau_J.cwiseQuotient(p.stiffness));
  plant.set_state(s);
  plant.set_drive_torques(tau_J.cwiseQuotient(p.gear_ratio));
  plant.set_external_wrench(f);
  for (int k = 0; k < 500; ++k) plant.step(1e-3);
  EXPECT_LT((plant.state().q_l - q0).cwiseAbs().maxCoeff(), 1e-9);
  EXPECT_LT(plant.state().qd_l.cwiseAbs().maxCoeff(), 1e-8);
  // Released, the same force moves the arm.
  plant.set_drive_torques(JointVector::Zero());
  for (int k = 0; k < 50; ++k) plant.step(1e-3);
  EXPECT_GT((plant.state().q_l - q0).cwiseAbs().maxCoeff(), 1e-6);
}

TEST(Plant, PlantMotorIsTheJointsMotorSide) {
  ElasticPlant plant(robot(), nominal_params(cfg()));
  plant.set_equilibrium(home());
  PlantMotor m2(plant, 1);
  EXPECT_EQ(m2.position_rad(), plant.state().q_m(1));
  m2.apply_torque(1.5, 1e-3);  // stores the torque; the plant advances in step()
  EXPECT_EQ(plant.drive_torque()(1), 1.5);
  EXPECT_EQ(m2.velocity_rad_s(), 0.0);
  plant.step(1e-3);
  EXPECT_EQ(m2.position_rad(), plant.state().q_m(1));
  EXPECT_EQ(m2.velocity_rad_s(), plant.state().qd_m(1));
  EXPECT_NE(m2.velocity_rad_s(), 0.0);
}

TEST(Plant, TheCounterSeesAllocations) {
  if (!ILCAN_PLANT_COUNT_MALLOC) GTEST_SKIP() << "malloc is interposed by a sanitizer";
  ElasticPlant plant(robot(), nominal_params(cfg()));
  g_plant_armed = true;
  const std::size_t start = g_plant_mallocs;
  const double f = plant.highest_mode_hz();  // dynamic-size eigensolver: allocates
  const std::size_t n = g_plant_mallocs - start;
  g_plant_armed = false;
  EXPECT_GE(n, 1U);
  EXPECT_GT(f, 0.0);
}

TEST(Plant, CyclicPathAllocatesNothing) {
  if (!ILCAN_PLANT_COUNT_MALLOC) GTEST_SKIP() << "malloc is interposed by a sanitizer";
  ElasticPlant plant(robot(), true_params(cfg(), ilcan::test::seed(), 1.0));  // with payload
  plant.set_equilibrium(home());
  PlantMotor m1(plant, 0);
  Vector6 f = Vector6::Zero();
  f(2) = -10.0;
  double sink = 0;
  std::size_t mallocs = 0;
  {
    g_plant_armed = true;
    const std::size_t start = g_plant_mallocs;
    for (int k = 0; k < 1000; ++k) {
      m1.apply_torque(0.1 * std::sin(0.01 * k), 1e-3);
      plant.set_external_wrench(k % 2 == 0 ? f : Vector6::Zero());
      plant.step(1e-3);
      sink += m1.position_rad() + plant.imu_specific_force_S().z() +
              plant.imu_angular_velocity_S().x() + plant.tcp_pose_WE().translation().x() +
              plant.joint_torque()(1) + plant.drive_torque()(0) + plant.energy_J();
    }
    mallocs = g_plant_mallocs - start;
    g_plant_armed = false;
  }
  EXPECT_EQ(mallocs, 0U);
  EXPECT_TRUE(std::isfinite(sink));
}

}  // namespace
}  // namespace ilcan::sim

namespace ilcan::sim {
namespace {

TEST(Plant, OneControlPeriodIsItsSubsteps) {
  // step(1 ms) at 5 kHz is five RK4 substeps of 0.2 ms: the same as five step(0.2 ms) calls.
  const PlantParams p = true_params(cfg(), ilcan::test::seed(), 1.0);
  ElasticPlant a(robot(), p);
  ElasticPlant b(robot(), p);
  auto g = rng(8);
  const JointVector q0 = random_q(g);
  a.set_equilibrium(q0);
  b.set_equilibrium(q0);
  a.set_drive_torque(2, 1.0);
  b.set_drive_torque(2, 1.0);
  for (int k = 0; k < 20; ++k) {
    a.step(1e-3);
    for (int i = 0; i < 5; ++i) b.step(1e-3 / 5);
  }
  EXPECT_EQ(a.state().q_l, b.state().q_l);
  EXPECT_EQ(a.state().qd_m, b.state().qd_m);
  EXPECT_NEAR(a.time_s(), 0.02, 1e-15);
  EXPECT_NE(a.state().q_l, q0);
  a.step(0.0);  // ignored
  a.step(std::nan(""));
  EXPECT_EQ(a.state().q_l, b.state().q_l);
}

TEST(Plant, RefusesParametersOutOfRange) {
  PlantParams p = nominal_params(cfg());
  p.stiffness(3) = -1.0;
  try {
    const ElasticPlant plant(robot(), p);
    ADD_FAILURE() << "no throw";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("joint 4: stiffness"), std::string::npos) << e.what();
  }
  p = nominal_params(cfg());
  p.payload_kg = -2.0;
  EXPECT_THROW(ElasticPlant(robot(), p), std::invalid_argument);
  config::RobotConfig five = cfg();
  five.joints.pop_back();
  EXPECT_THROW((void)nominal_params(five), std::invalid_argument);
}

}  // namespace
}  // namespace ilcan::sim
