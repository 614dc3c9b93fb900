// The automatic Q choice (q_choice.hpp): every choice meets its margin, recomputed with the
// convergence check's own rates; the next cut-off of the grid does not (the choice is the
// largest); more uncertainty never raises a cut-off; bad bounds are refused.
#include "ilcan/ilc/q_choice.hpp"

#include <gtest/gtest.h>

#include <algorithm>

#include "ilc_test_util.hpp"
#include "ilcan/ilc/learn.hpp"

namespace ilcan::ilc {
namespace {

TEST(QChoice, IsTheLargestCutOffWithinTheMargin) {
  const config::RobotConfig& cfg = testing::default_config();
  const NominalJoints joints = model::elastic_joints(cfg);
  model::JointVector amp;
  amp << 0.2, 0.15, 0.15, 0.4, 0.4, 0.5;
  const model::JointTrajectory traj = testing::out_and_back(testing::home(), amp, 0.5);
  const InertiaRange range = load_inertia_range(testing::m16ib20(), traj, 10);
  const ModelUncertainty u{0.3, 0.3, 0.3};
  const auto c = choose_q(cfg, joints, true, range, traj.period_s, u, {2});
  ModelUncertainty wider{0.5, 0.5, 0.5};
  const auto w = choose_q(cfg, joints, true, range, traj.period_s, wider, {2});
  for (std::size_t i = 0; i < joints.size(); ++i) {
    ASSERT_TRUE(c[i].feasible) << "joint " << i + 1;
    EXPECT_LT(c[i].beta_r, kQBetaMargin);
    EXPECT_LT(c[i].beta_u, kQBetaMargin);
    // The same rates from convergence_rates at the chosen Q, worst over the corners of the set.
    const ZeroPhaseLowPass q(c[i].cutoff_hz, traj.period_s, c[i].order);
    double br = 0;
    for (double m : {std::min(range.min[i], joints[i].load_inertia) * 0.7,
                     std::max(range.max[i], joints[i].load_inertia) * 1.3}) {
      for (double k : {0.7, 1.3}) {
        model::ElasticJoint a = joints[i];
        a.load_inertia = m;
        a.stiffness *= k;
        br = std::max(br, convergence_rates(joints[i], a, cfg.joints[i].pid, q, true).beta_r.value);
      }
    }
    EXPECT_LE(br, c[i].beta_r + 1e-12) << "joint " << i + 1;
    // The next grid step is over the margin (unless the grid ends).
    const auto at = std::find(kQScaleGrid.begin(), kQScaleGrid.end(), c[i].scale);
    ASSERT_NE(at, kQScaleGrid.end());
    if (at + 1 != kQScaleGrid.end()) {
      const auto one = choose_q(cfg, joints, true, range, traj.period_s, u, {2});
      EXPECT_EQ(one[i].scale, c[i].scale);  // deterministic
      const ZeroPhaseLowPass next(*(at + 1) * joints[i].anti_resonance_hz(), traj.period_s, 2);
      double worst = 0;
      for (double m : {std::min(range.min[i], joints[i].load_inertia) * 0.7, joints[i].load_inertia,
                       std::max(range.max[i], joints[i].load_inertia) * 1.3})
        for (double k : {0.7, 1.0, 1.3})
          for (double mm : {0.7, 1.0, 1.3}) {
            model::ElasticJoint a = joints[i];
            a.load_inertia = m;
            a.stiffness *= k;
            a.motor_inertia *= mm;
            const Rates r = convergence_rates(joints[i], a, cfg.joints[i].pid, next, true);
            worst = std::max({worst, r.beta_r.value, r.beta_u.value});
          }
      EXPECT_GE(worst, kQBetaMargin - 1e-9) << "joint " << i + 1 << ": a larger cut-off fits";
    }
    EXPECT_LE(w[i].cutoff_hz, c[i].cutoff_hz) << "joint " << i + 1;
  }
  EXPECT_THROW((void)choose_q(cfg, joints, true, range, traj.period_s, {-0.1, 0.3, 0.3}),
               std::invalid_argument);
  EXPECT_THROW((void)choose_q(cfg, joints, true, range, traj.period_s, u, {3}),
               std::invalid_argument);
  EXPECT_NE(describe(c, cfg).find("j1: Q "), std::string::npos);
}

}  // namespace
}  // namespace ilcan::ilc
