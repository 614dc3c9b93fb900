// Settings by name, the gains of eq. (31) against hand-computed cases, the learning filters'
// realizations against L P̂_u = 1 in the Q band (sinusoids through the time-domain operators),
// and the LearnState file.
#include "ilcan/ilc/learning.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <numbers>
#include <functional>
#include <string>
#include <unistd.h>

#include "ilc_test_util.hpp"
#include "ilcan/ilc/learn_state.hpp"

namespace ilcan::ilc {
namespace {

using Complex = std::complex<double>;
constexpr double kPi = std::numbers::pi;
constexpr double kT = 1e-3;

TEST(Settings, ParseAndPrintTheFourNames) {
  for (const char* n : {"RefILC(L)", "TrqILC(L)", "RefILC(L)+TrqILC(L)", "RefILC(M)+TrqILC(M)"}) {
    EXPECT_EQ(to_string(parse_setting(n)), n);
  }
  EXPECT_TRUE(learns_load_side(Setting::kHybridLoad));
  EXPECT_FALSE(learns_load_side(Setting::kHybridMotor));
  try {
    (void)parse_setting("refilc(l)");
    FAIL();
  } catch (const std::invalid_argument& e) {
    const std::string m = e.what();
    for (const char* n : {"\"RefILC(L)\"", "\"TrqILC(L)\"", "\"RefILC(L)+TrqILC(L)\"",
                          "\"RefILC(M)+TrqILC(M)\""}) {
      EXPECT_NE(m.find(n), std::string::npos) << m;
    }
  }
  EXPECT_DOUBLE_EQ(fixed_gains(Setting::kRefIlcLoad).gamma_r, 1.0);
  EXPECT_DOUBLE_EQ(fixed_gains(Setting::kRefIlcLoad).gamma_u, 0.0);
  EXPECT_DOUBLE_EQ(fixed_gains(Setting::kTrqIlcLoad).gamma_r, 0.0);
  EXPECT_DOUBLE_EQ(fixed_gains(Setting::kTrqIlcLoad).gamma_u, 1.0);
  EXPECT_THROW((void)fixed_gains(Setting::kHybridLoad), std::invalid_argument);
}

TEST(HybridGains, Eq31ByHand) {
  // 6/1 · |1.1 − 1| = 0.6
  EXPECT_NEAR(gamma_u(1.0, 1.1, 1.0), 0.6, 1e-12);
  // 6/0.5 · |1.05 − 1| = 0.6
  EXPECT_NEAR(gamma_u(0.5, 1.05, 1.0), 0.6, 1e-12);
  // 6 · 0.01 = 0.06 → lower clamp 0.2
  EXPECT_NEAR(gamma_u(1.0, 1.01, 1.0), 0.2, 1e-12);
  // decrease counts as change: 6 · |0.9 − 1| = 0.6
  EXPECT_NEAR(gamma_u(1.0, 0.9, 1.0), 0.6, 1e-12);
  // 6/0.2 · 1 = 30 → upper clamp 1
  EXPECT_NEAR(gamma_u(0.2, 2.0, 1.0), 1.0, 1e-12);
  EXPECT_NEAR(gamma_u(0.3, 0.0, 0.0), 0.2, 1e-12);
  EXPECT_NEAR(gamma_u(0.3, 1.0, 0.0), 1.0, 1e-12);
  // (1 − 0.8·0.6) · min(2·0.1/1, 1) = 0.52 · 0.2
  EXPECT_NEAR(gamma_r(0.6, 0.1, 1.0), 0.104, 1e-12);
  // (1 − 0.16) · min(1.6, 1)
  EXPECT_NEAR(gamma_r(0.2, 0.8, 1.0), 0.84, 1e-12);
  // initial values are consistent with (31b): γ_u,0 = 1, e_0 = e_0
  EXPECT_NEAR(gamma_r(kInitialGains.gamma_u, 3.0, 3.0), kInitialGains.gamma_r, 1e-12);
  EXPECT_THROW((void)gamma_u(0.0, 1.0, 1.0), std::invalid_argument);
  EXPECT_THROW((void)gamma_r(0.5, -1.0, 1.0), std::invalid_argument);
}

//! Complex gain of a linear operator at f, measured on sin(2πft) in the middle of the record.
Complex measure(const std::function<Signal(double)>& op, double f) {
  const Signal y = op(f);
  const Eigen::Index n = y.size();
  double ss = 0, sc = 0, cc = 0, ys = 0, yc = 0;
  for (Eigen::Index j = n / 4; j < 3 * n / 4; ++j) {
    const double s = std::sin(2 * kPi * f * static_cast<double>(j) * kT);
    const double c = std::cos(2 * kPi * f * static_cast<double>(j) * kT);
    ss += s * s, sc += s * c, cc += c * c, ys += y(j) * s, yc += y(j) * c;
  }
  const double det = ss * cc - sc * sc;
  const double a = (ys * cc - yc * sc) / det;  // sin coefficient
  const double b = (yc * ss - ys * sc) / det;  // cos coefficient
  return {a, b};  // sin → a sin + b cos = Re/Im of the gain (cos = sin shifted by +90°)
}

Signal wave(double f, int d) {  // d-th derivative of sin(2πft)
  const Eigen::Index n = 6000;
  const double w = 2 * kPi * f;
  Signal x(n);
  for (Eigen::Index j = 0; j < n; ++j) {
    x(j) = std::pow(w, d) * std::sin(w * static_cast<double>(j) * kT + d * kPi / 2);
  }
  return x;
}

TEST(LearningFilters, InvertTheNominalPlantInTheQBand) {
  const NominalJoints joints = model::elastic_joints(testing::default_config());
  for (const model::ElasticJoint& j : joints) {
    const double fc = j.anti_resonance_hz();
    const model::TransferFunction p_mu = model::P_mu(j);
    const model::TransferFunction p_lu = model::P_lu(j);
    for (double f = 0.5; f <= fc; f *= 1.6) {
      const Complex s(0, 2 * kPi * f);
      // L_r (load) = P̂_lu⁻¹ P̂_mu on an error, derivatives by central differences.
      const Complex lr = measure(
          [&](double ff) {
            const Signal e = wave(ff, 0);
            return motor_from_load(j, e, central_derivative(e, kT),
                                   central_second_derivative(e, kT), kT);
          },
          f);
      EXPECT_NEAR(std::abs(lr * p_lu(s) / p_mu(s) - 1.0), 0.0, 1e-2) << "L_r at " << f << " Hz";
      // L_u (load) = (P̂_lu s²)⁻¹ on q̈_l (q̇_l exact as from the estimator).
      const Complex lu = measure(
          [&](double ff) {
            const Signal a = wave(ff, 0);
            const Signal v = wave(ff, -1);
            return torque_from_load_motion(j, v, a, central_derivative(a, kT),
                                           central_second_derivative(a, kT), kT);
          },
          f);
      EXPECT_NEAR(std::abs(lu * p_lu(s) * s * s - 1.0), 0.0, 1e-2) << "L_u(L) at " << f << " Hz";
      // L_u (motor) = (P̂_mu s)⁻¹ on q̇_m.
      const Complex lm = measure(
          [&](double ff) {
            const Signal v = wave(ff, 0);
            return torque_from_motor_motion(j, v, central_derivative(v, kT), kT);
          },
          f);
      EXPECT_NEAR(std::abs(lm * p_mu(s) * s - 1.0), 0.0, 1e-2) << "L_u(M) at " << f << " Hz";
    }
  }
}

TEST(LearnState, RoundTripsThroughAnAtomicFile) {
  LearnState s = initial_learn_state(Setting::kHybridMotor);
  s.iteration = 4;
  for (std::size_t i = 0; i < s.joints.size(); ++i) {
    s.joints[i] = {0.2 + 0.1 * static_cast<double>(i), 0.31, 1.0 / 3.0, 2e-3, 1e-4, 3};
  }
  const std::filesystem::path dir =
      std::filesystem::temp_directory_path() / ("ilcan_learn_state_" + std::to_string(::getpid()));
  std::filesystem::create_directories(dir);
  const std::string path = (dir / "state.yaml").string();
  write_learn_state(path, s);
  write_learn_state(path, s);  // replaces
  const LearnState r = read_learn_state(path);
  EXPECT_EQ(r.setting, s.setting);
  EXPECT_EQ(r.iteration, 4u);
  for (std::size_t i = 0; i < s.joints.size(); ++i) {
    EXPECT_EQ(r.joints[i].gamma_u, s.joints[i].gamma_u);
    EXPECT_EQ(r.joints[i].ep_norm2, s.joints[i].ep_norm2);
    EXPECT_EQ(r.joints[i].best_iteration, 3u);
  }
  EXPECT_EQ(std::distance(std::filesystem::directory_iterator(dir), {}), 1);  // no temporary left
  const LearnState fresh = parse_learn_state(format_learn_state(initial_learn_state(Setting::kRefIlcLoad)), "x");
  EXPECT_TRUE(std::isinf(fresh.joints[0].best_rms));
  {
    std::ofstream(path) << "format_version: 1\nsetting: RefILC(X)\niteration: 0\njoints: []\n";
  }
  try {
    (void)read_learn_state(path);
    FAIL();
  } catch (const LearnStateError& e) {
    EXPECT_NE(std::string(e.what()).find("RefILC(L)+TrqILC(L)"), std::string::npos) << e.what();
  }
  std::filesystem::remove_all(dir);
}

}  // namespace
}  // namespace ilcan::ilc
