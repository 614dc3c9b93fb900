// Shared helpers of the model tests: the shipped robot, seeded random postures, a synthetic
// arm written as URDF text with an independent (plain Eigen) forward kinematics, and
// finite-difference tools.
#pragma once

#include <gtest/gtest.h>

#include <cmath>
#include <cstdint>
#include <numbers>
#include <random>
#include <sstream>
#include <string>
#include <vector>

#include "ilcan/config/robot_config.hpp"
#include "ilcan/model/robot_model.hpp"
#include "ilcan/model/types.hpp"
#include "test_options.hpp"

namespace ilcan::model::testing {

inline std::string source_path(const std::string& rel) {
  return std::string(ILCAN_SOURCE_DIR) + "/" + rel;
}

inline const config::RobotConfig& default_config() {
  static const config::RobotConfig cfg =
      config::load_robot_config(source_path("config/default.yaml"));
  return cfg;
}

//! The shipped robot with the default configuration's IMU mounting.
inline const RobotModel& m16ib20() {
  static const RobotModel m = RobotModel::from_config(default_config());
  return m;
}

//! A generator seeded from --seed and a per-test salt, so tests do not share streams.
inline std::mt19937_64 rng(std::uint64_t salt) {
  return std::mt19937_64(ilcan::test::seed() * 0x9E3779B97F4A7C15ULL + salt);
}

//! Cases per property test (--count), at least `min`.
inline std::uint64_t cases(std::uint64_t min = 1) {
  return std::max<std::uint64_t>(min, ilcan::test::count());
}

//! Uniform posture inside the limits (infinite limits replaced by ±π).
inline JointVector random_q(const RobotModel& m, std::mt19937_64& g) {
  JointVector q;
  for (int i = 0; i < kJoints; ++i) {
    const auto& lim = m.limits()[static_cast<std::size_t>(i)];
    const double lo = std::isfinite(lim.lower) ? lim.lower : -std::numbers::pi;
    const double hi = std::isfinite(lim.upper) ? lim.upper : std::numbers::pi;
    q(i) = std::uniform_real_distribution<double>(lo, hi)(g);
  }
  return q;
}

//! Uniform vector in [-scale, scale]^6.
inline JointVector random_vec(std::mt19937_64& g, double scale) {
  JointVector v;
  for (int i = 0; i < kJoints; ++i) v(i) = std::uniform_real_distribution<double>(-scale, scale)(g);
  return v;
}

//! URDF's rpy convention: R = Rz(yaw) Ry(pitch) Rx(roll).
inline Matrix3d rpy(double r, double p, double y) {
  return (Eigen::AngleAxisd(y, Vector3d::UnitZ()) * Eigen::AngleAxisd(p, Vector3d::UnitY()) *
          Eigen::AngleAxisd(r, Vector3d::UnitX()))
      .toRotationMatrix();
}

//! Angular velocity [rad/s] from R(t+h) and R(t−h) by a central difference.
inline Vector3d omega_fd(const Matrix3d& R_plus, const Matrix3d& R_minus, double h) {
  const Eigen::AngleAxisd aa(R_plus * R_minus.transpose());
  return aa.axis() * aa.angle() / (2.0 * h);
}

// --- A synthetic arm: skewed origins and axes, rotated inertials, fixed joints with mass ------

struct SynthBody {
  std::string name;
  std::string joint;   // joint from the previous body
  bool fixed = false;  // fixed joint
  Vector3d xyz;        // joint origin in the parent
  Vector3d rpy_o;      // joint origin rpy
  Vector3d axis;       // joint axis in the child (need not be unit)
  double mass = 0;     // 0: no <inertial>
  Vector3d com;        // inertial origin xyz
  Vector3d rpy_i;      // inertial origin rpy
  Vector3d principal;  // principal moments about the com
  Vector3d rpy_p;      // principal axes in the inertial frame
};

inline std::vector<SynthBody> synthetic_arm() {
  using V = Vector3d;
  return {
      {"a1", "s1", false, V(0.1, -0.05, 0.3), V(0.1, -0.2, 0.3), V(0, 0, 1), 20,
       V(0.02, 0.01, 0.15), V(0.3, 0.1, -0.2), V(0.5, 0.6, 0.4), V(0.2, 0.1, 0.3)},
      {"a2", "s2", false, V(0.2, 0.1, 0.25), V(1.2, 0.3, -0.4), V(0, 1, 0.2), 12, V(0.1, 0.0, 0.2),
       V(-0.5, 0.2, 0.1), V(0.3, 0.35, 0.1), V(-0.4, 0.3, 0.2)},
      {"a2b", "s2b", true, V(0.3, 0, 0.05), V(0, 0.5, 0), V(1, 0, 0), 3, V(0.0, 0.05, 0.0),
       V(0.0, 0.0, 0.7), V(0.02, 0.03, 0.04), V(0.1, 0.2, -0.3)},
      {"a3", "s3", false, V(0.4, -0.1, 0), V(-0.3, 0.2, 0.9), V(-1, 0, 0), 8, V(0.15, 0.02, -0.03),
       V(0.2, -0.7, 0.4), V(0.05, 0.2, 0.22), V(0.6, -0.1, 0.2)},
      {"a4", "s4", false, V(0.05, 0.3, 0.1), V(0.7, -0.6, 0.1), V(0.3, -0.5, 0.8), 4,
       V(0.0, 0.1, 0.05), V(1.0, 0.0, 0.5), V(0.03, 0.04, 0.05), V(0.0, 0.9, 0.0)},
      {"a5", "s5", false, V(0.25, 0, -0.1), V(0, 0, 1.5707963), V(0, 0, -1), 2, V(0.05, 0, 0),
       V(0, 0, 0), V(0.01, 0.012, 0.015), V(0.3, 0.3, 0.3)},
      {"a6", "s6", false, V(0.1, 0.05, 0), V(-1.0, 0.4, 0.2), V(1, 1, 0), 1, V(0.01, 0.02, 0.03),
       V(0.4, 0.2, -0.1), V(0.002, 0.003, 0.004), V(-0.2, 0.5, 0.1)},
      {"tool", "s7", true, V(0.02, 0.03, 0.15), V(3.1, 0.2, -0.7), V(1, 0, 0), 0.7,
       V(0.0, 0.0, 0.05), V(0.1, 0.0, 0.0), V(0.001, 0.001, 0.0015), V(0.0, 0.0, 0.4)},
  };
}

//! Inertia about the com in the inertial frame (what the URDF lists).
inline Matrix3d inertia_in_inertial_frame(const SynthBody& b) {
  const Matrix3d Q = rpy(b.rpy_p.x(), b.rpy_p.y(), b.rpy_p.z());
  return Q * b.principal.asDiagonal() * Q.transpose();
}

//! Inertia about the com in the body frame (the oracle's own rotation).
inline Matrix3d inertia_in_body_frame(const SynthBody& b) {
  const Matrix3d R = rpy(b.rpy_i.x(), b.rpy_i.y(), b.rpy_i.z());
  return R * inertia_in_inertial_frame(b) * R.transpose();
}

inline std::string urdf_of(const std::vector<SynthBody>& bodies) {
  std::ostringstream x;
  x.precision(17);
  x << "<?xml version=\"1.0\"?>\n<robot name=\"synth\">\n  <link name=\"base\"/>\n";
  for (const auto& b : bodies) {
    x << "  <link name=\"" << b.name << "\">";
    if (b.mass > 0) {
      const Matrix3d I = inertia_in_inertial_frame(b);
      x << "<inertial><origin xyz=\"" << b.com.transpose() << "\" rpy=\"" << b.rpy_i.transpose()
        << "\"/><mass value=\"" << b.mass << "\"/><inertia ixx=\"" << I(0, 0) << "\" ixy=\""
        << I(0, 1) << "\" ixz=\"" << I(0, 2) << "\" iyy=\"" << I(1, 1) << "\" iyz=\"" << I(1, 2)
        << "\" izz=\"" << I(2, 2) << "\"/></inertial>";
    }
    x << "</link>\n";
  }
  std::string parent = "base";
  for (const auto& b : bodies) {
    x << "  <joint name=\"" << b.joint << "\" type=\"" << (b.fixed ? "fixed" : "revolute")
      << "\"><parent link=\"" << parent << "\"/><child link=\"" << b.name << "\"/><origin xyz=\""
      << b.xyz.transpose() << "\" rpy=\"" << b.rpy_o.transpose() << "\"/>";
    if (!b.fixed) {
      x << "<axis xyz=\"" << b.axis.transpose() << "\"/>"
        << "<limit lower=\"-3\" upper=\"3\" effort=\"100\" velocity=\"2\"/>";
    }
    x << "</joint>\n";
    parent = b.name;
  }
  x << "</robot>\n";
  return x.str();
}

//! The synthetic arm's body poses in W, by plain Eigen (independent of KDL).
inline std::vector<Isometry3d> synthetic_poses(const std::vector<SynthBody>& bodies,
                                               const JointVector& q) {
  std::vector<Isometry3d> X;
  Isometry3d X_WP = Isometry3d::Identity();
  int j = 0;
  for (const auto& b : bodies) {
    Isometry3d X_PJ = Isometry3d::Identity();
    X_PJ.linear() = rpy(b.rpy_o.x(), b.rpy_o.y(), b.rpy_o.z());
    X_PJ.translation() = b.xyz;
    Isometry3d X_JC = Isometry3d::Identity();
    if (!b.fixed) X_JC.linear() = Eigen::AngleAxisd(q(j++), b.axis.normalized()).toRotationMatrix();
    X_WP = X_WP * X_PJ * X_JC;
    X.push_back(X_WP);
  }
  return X;
}

}  // namespace ilcan::model::testing
