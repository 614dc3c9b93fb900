#include "ilcan/model/trajectory.hpp"

#include <Eigen/LU>
#include <Eigen/SVD>
#include <cmath>
#include <cstdio>
#include <string>

#include "ilcan/model/kinematics.hpp"

namespace ilcan::model {

namespace {

// "%.*f" for fixed(v, digits), "%.*g" for general(v, digits).
std::string fixed(double v, int digits) {
  char buf[64];
  std::snprintf(buf, sizeof buf, "%.*f", digits, v);
  return buf;
}
std::string general(double v, int digits = 3) {
  char buf[64];
  std::snprintf(buf, sizeof buf, "%.*g", digits, v);
  return buf;
}

// Joint posture, velocity and acceleration at one time.
struct JointState {
  JointVector q = JointVector::Zero();
  JointVector qd = JointVector::Zero();
  JointVector qdd = JointVector::Zero();
  double sigma_min = 0;  // smallest singular value of J_WE (only when asked for)
};

class Generator {
 public:
  Generator(const RobotModel& model, const CartesianPath& path, const Matrix3d& R_WE,
            const std::string& name, double period_s, const TrajectoryOptions& options)
      : model_(model),
        ws_(model),
        path_(path),
        R_WE_(R_WE),
        name_(name),
        T_(period_s),
        options_(options) {}

  [[noreturn]] void fail(double t, std::size_t j, const std::string& what) const {
    throw TrajectoryError("trajectory '" + name_ + "' at t = " + fixed(t, 4) + " s (sample " +
                          std::to_string(j) + "): " + what);
  }
  std::string joint(int i) const {
    return "joint " + std::to_string(i + 1) + " (" +
           model_.joint_names()[static_cast<std::size_t>(i)] + ")";
  }

  // q, q̇, q̈ at t from a warm start; sample index j only names the place in messages.
  JointState state(double t, const JointVector& q_warm, std::size_t j, bool with_sigma) {
    const CartesianJet x = path_.at(t);
    Isometry3d X = Isometry3d::Identity();
    X.linear() = R_WE_;
    X.translation() = x[0];
    const IkResult ik = solve_ik(model_, ws_, X, q_warm, options_.ik);
    if (!ik.converged)
      fail(t, j,
           "the TCP target (" + fixed(x[0].x(), 4) + ", " + fixed(x[0].y(), 4) + ", " +
               fixed(x[0].z(), 4) +
               ") m with the held orientation is out of reach: the inverse kinematics "
               "did not converge (residual " +
               general(ik.position_error_m, 3) + " m, " + general(ik.orientation_error_rad, 3) +
               " rad after " + std::to_string(ik.iterations) +
               " iterations; expected <= " + general(options_.ik.tolerance_m, 1) + " m)");
    JointState s;
    s.q = ik.q;
    const Jacobian J = jacobian_WE(model_, ws_, s.q);
    if (with_sigma) s.sigma_min = Eigen::JacobiSVD<Jacobian>(J).singularValues()(kJoints - 1);
    const Eigen::PartialPivLU<Jacobian> lu(J);
    Vector6 v = Vector6::Zero();
    v.head<3>() = x[1];
    s.qd = lu.solve(v);
    Vector6 a = Vector6::Zero();
    a.head<3>() = x[2];
    s.qdd = lu.solve(a - jacobian_dot_qdot_WE(model_, ws_, s.q, s.qd));
    return s;
  }

  JointTrajectory run(const JointVector& q_seed) {
    const double duration = path_.duration_s();
    const auto M = static_cast<std::size_t>(std::ceil(duration / T_ - 1e-9)) + 1;
    JointTrajectory out;
    out.name = name_;
    out.period_s = T_;
    for (auto& d : out.derivative) d.resize(kJoints, static_cast<Eigen::Index>(M));
    out.p_WE.resize(3, static_cast<Eigen::Index>(M));
    out.X_WE_start.linear() = R_WE_;
    out.X_WE_start.translation() = path_.at(0.0)[0];

    const double h = options_.derivative_step_s;
    const auto& lim = model_.limits();
    JointState prev;
    for (std::size_t j = 0; j < M; ++j) {
      const double t = static_cast<double>(j) * T_;
      const JointVector warm =
          j == 0 ? q_seed : JointVector(prev.q + prev.qd * T_ + 0.5 * prev.qdd * T_ * T_);
      const JointState s = state(t, warm, j, true);
      for (int i = 0; i < kJoints; ++i) {
        const auto& l = lim[static_cast<std::size_t>(i)];
        if (s.q(i) < l.lower || s.q(i) > l.upper)
          fail(t, j,
               joint(i) + " at " + fixed(s.q(i), 4) +
                   " rad is outside its position "
                   "limits [" +
                   fixed(l.lower, 4) + ", " + fixed(l.upper, 4) + "] rad (URDF)");
      }
      if (s.sigma_min < options_.min_singular_value)
        fail(t, j,
             "the posture is near a singularity: smallest singular value of J_WE " +
                 general(s.sigma_min, 3) +
                 ", expected >= " + general(options_.min_singular_value, 3));
      for (int i = 0; i < kJoints; ++i) {
        const double vl = lim[static_cast<std::size_t>(i)].velocity;
        if (std::abs(s.qd(i)) > vl)
          fail(t, j,
               joint(i) + " velocity " + fixed(s.qd(i), 4) + " rad/s exceeds its limit " +
                   fixed(vl, 4) + " rad/s (URDF)");
        if (j > 0 && std::abs(s.q(i) - prev.q(i)) > vl * T_)
          fail(t, j,
               joint(i) + " moves " + general(s.q(i) - prev.q(i), 4) +
                   " rad in one period, more than its velocity limit " + fixed(vl, 4) +
                   " rad/s allows (" + general(vl * T_, 4) +
                   " rad): the inverse kinematics changed branch");
      }
      // q⃛ and q⁗: 5-point central differences of q̈ off the grid (see the header).
      std::array<JointVector, 5> qdd;  // at t − 2h, t − h, t, t + h, t + 2h
      qdd[2] = s.qdd;
      for (int k : {-2, -1, 1, 2}) {
        const double dt = k * h;
        const JointVector w = s.q + s.qd * dt + 0.5 * s.qdd * dt * dt;
        qdd[static_cast<std::size_t>(k + 2)] = state(t + dt, w, j, false).qdd;
      }
      const auto c = static_cast<Eigen::Index>(j);
      out.derivative[0].col(c) = s.q;
      out.derivative[1].col(c) = s.qd;
      out.derivative[2].col(c) = s.qdd;
      out.derivative[3].col(c) = (qdd[0] - 8 * qdd[1] + 8 * qdd[3] - qdd[4]) / (12 * h);
      out.derivative[4].col(c) =
          (-qdd[0] + 16 * qdd[1] - 30 * qdd[2] + 16 * qdd[3] - qdd[4]) / (12 * h * h);
      out.p_WE.col(c) = path_.at(t)[0];
      prev = s;
    }
    return out;
  }

 private:
  const RobotModel& model_;
  ModelWorkspace ws_;
  const CartesianPath& path_;
  Matrix3d R_WE_;
  std::string name_;
  double T_;
  TrajectoryOptions options_;
};

}  // namespace

JointTrajectory make_trajectory(const RobotModel& model, const CartesianPath& path,
                                const Matrix3d& R_WE, const JointVector& q_seed, double period_s,
                                const std::string& name, const TrajectoryOptions& options) {
  if (!(std::isfinite(period_s) && period_s > 0 && period_s <= 1.0))
    throw TrajectoryError("trajectory '" + name +
                          "': expected a sample period in (0, 1] s, found " + general(period_s));
  if (!(std::isfinite(options.derivative_step_s) && options.derivative_step_s > 0))
    throw TrajectoryError("trajectory '" + name + "': expected a derivative step > 0 s, found " +
                          general(options.derivative_step_s));
  if (!q_seed.allFinite() || !R_WE.allFinite() ||
      !(R_WE * R_WE.transpose()).isApprox(Matrix3d::Identity(), 1e-9))
    throw TrajectoryError("trajectory '" + name +
                          "': expected a finite seed posture and a rotation matrix R_WE");
  Generator g(model, path, R_WE, name, period_s, options);
  return g.run(q_seed);
}

JointTrajectory make_trajectory(const RobotModel& model, const config::TrajectorySpec& spec,
                                double period_s) {
  const std::string where =
      "trajectory '" + spec.name + "'" + (spec.source.empty() ? "" : " (" + spec.source + ")");
  CartesianPath path = [&] {
    try {
      return CartesianPath::from_spec(spec);
    } catch (const std::invalid_argument& e) {
      throw TrajectoryError(where + ": " + e.what());
    }
  }();
  JointVector q_seed;
  for (int i = 0; i < kJoints; ++i) q_seed(i) = spec.seed_posture_rad[static_cast<std::size_t>(i)];
  if (!q_seed.allFinite()) throw TrajectoryError(where + ": expected a finite seed posture");
  Matrix3d R_WE;
  if (spec.rpy_WE_rad) {
    const auto& r = *spec.rpy_WE_rad;
    R_WE = (Eigen::AngleAxisd(r[2], Vector3d::UnitZ()) *
            Eigen::AngleAxisd(r[1], Vector3d::UnitY()) * Eigen::AngleAxisd(r[0], Vector3d::UnitX()))
               .toRotationMatrix();
  } else {
    ModelWorkspace ws(model);
    R_WE = pose_WE(model, ws, q_seed).linear();
  }
  return make_trajectory(model, path, R_WE, q_seed, period_s, spec.name);
}

}  // namespace ilcan::model
