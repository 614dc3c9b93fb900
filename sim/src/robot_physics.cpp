// The physics of the virtual robot bound to its devices (robot_physics.hpp).
#include "ilcan/sim/robot_physics.hpp"

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <cstdio>
#include <limits>
#include <numbers>
#include <stdexcept>

namespace ilcan::sim {

JointVector home_posture() noexcept {
  JointVector q = JointVector::Zero();
  q(4) = -std::numbers::pi / 2.0;
  return q;
}

JointVector set_equilibrium_at_motor(ElasticPlant& plant, const JointVector& q_m, double tol_rad,
                                     int max_iterations) {
  const JointVector& N = plant.params().gear_ratio;
  JointVector q_l = q_m.cwiseQuotient(N);
  JointVector residual = JointVector::Zero();
  for (int it = 0; it <= max_iterations; ++it) {
    plant.set_equilibrium(q_l);
    residual = q_m - plant.state().q_m;
    if (residual.allFinite() && residual.cwiseAbs().maxCoeff() <= tol_rad) return q_l;
    q_l += residual.cwiseQuotient(N);
  }
  int j = 0;
  const double worst = residual.cwiseAbs().maxCoeff(&j);
  char msg[256];
  std::snprintf(msg, sizeof msg,
                "set_equilibrium_at_motor: joint %d: expected the rest motor angle within %.3g "
                "rad of the requested %.9g rad after %d iterations, found %.3g rad off (the "
                "spring cannot hold gravity there)",
                j + 1, tol_rad, q_m(j), max_iterations, worst);
  throw std::invalid_argument(msg);
}

model::RobotModel true_model(const config::RobotConfig& cfg, std::uint64_t seed,
                             double mismatch_scale, const RealismOptions& realism) {
  model::ModelEdits edits;
  GaussianSource g(seed ^ 0x70017001C0DE5EEDULL);
  const double s = mismatch_scale;
  const auto sym = [&](double bound) { return (2.0 * g.uniform() - 1.0) * bound * s; };
  for (model::Vector3d& d : edits.joint_origin_offset_m)
    for (int a = 0; a < 3; ++a) d(a) = sym(realism.kinematic_error_m);
  if (realism.tool.use_config_tool && cfg.tool) {
    const config::ToolConfig& t = *cfg.tool;
    model::BodyInertial& b = edits.tool_E;
    b.name = "tool";
    b.mass = t.mass_kg * (1.0 + sym(realism.tool.mass_tolerance));
    for (int a = 0; a < 3; ++a)
      b.p_LC(a) = t.com_m[static_cast<std::size_t>(a)] + sym(realism.tool.com_tolerance_m);
    const auto& i = t.inertia_kgm2;  // ixx iyy izz ixy ixz iyz
    model::Matrix3d I;
    I << i[0], i[3], i[4], i[3], i[1], i[5], i[4], i[5], i[2];
    // Principal moments each scaled, axes kept: I = V diag(λ (1 + ε)) Vᵀ.
    const Eigen::SelfAdjointEigenSolver<model::Matrix3d> eig(I);
    model::Vector3d l = eig.eigenvalues();
    for (int a = 0; a < 3; ++a) l(a) *= 1.0 + sym(realism.tool.inertia_tolerance);
    b.I_C_L = eig.eigenvectors() * l.asDiagonal() * eig.eigenvectors().transpose();
  }
  return model::RobotModel::from_config(cfg, edits);
}

namespace {

RealismOptions preset_of(const PhysicsOptions& o) {
  return realism_preset(o.realism, o.realism_off);
}

ImuNoise imu_noise_of(const PhysicsOptions& o) {
  return preset_of(o).ideal_imu_noise ? ImuNoise::none() : o.imu_noise;
}

}  // namespace

RobotPhysics::RobotPhysics(const config::RobotConfig& cfg, const PhysicsOptions& options)
    : model_(true_model(cfg, options.seed, options.mismatch_scale, preset_of(options))),
      period_s_(static_cast<double>(cfg.control_period_us) * 1e-6),
      plant_(model_, sim::true_params(cfg, options.seed, options.mismatch_scale, preset_of(options))),
      imu_(plant_, imu_noise_of(options),
           options.noise_seed.value_or(options.seed) ^ 0x1A2B3C4D5E6F7081ULL,
           preset_of(options).imu),
      tracker_(options.tracker, options.noise_seed.value_or(options.seed) ^ 0x7E57ED5EED000001ULL) {
  plant_.set_disturbance_seed(options.noise_seed.value_or(options.seed) ^ 0xD157AB5EED000002ULL);
  if (options.initial_q_m) {
    if (options.initial_q_l)
      throw std::invalid_argument(
          "PhysicsOptions: initial_q_l and initial_q_m both set; expected one start");
    (void)set_equilibrium_at_motor(plant_, *options.initial_q_m);
  } else {
    plant_.set_equilibrium(options.initial_q_l.value_or(home_posture()));
  }
  for (int j = 0; j < kJoints; ++j) {
    motors_.push_back(std::make_unique<PlantMotor>(plant_, static_cast<std::size_t>(j)));
    plant_.set_brake(static_cast<std::size_t>(j), true);
  }
}

RobotPhysics::~RobotPhysics() = default;

void RobotPhysics::update(std::span<DriveEmulator* const> drives, ImuNode* imu) noexcept {
  std::uint64_t syncs = std::numeric_limits<std::uint64_t>::max();
  for (std::size_t j = 0; j < drives.size(); ++j) {
    const DriveEmulator& d = *drives[j];
    const DriveState s = d.state();
    // Quick stop active after its ramp (options 5–8 stay there): the drive holds the motor at
    // rest, modelled as the brake (an ideal zero-speed hold), not a coasting motor.
    plant_.set_brake(j, s != DriveState::kOperationEnabled &&
                            !(s == DriveState::kQuickStopActive && d.quick_stop_braking()));
    syncs = std::min(syncs, d.device().stats().syncs);
  }
  if (imu != nullptr) syncs = std::min(syncs, imu->device().stats().syncs);
  if (!based_) {
    sync_base_ = syncs;
    based_ = true;
  }
  // The torque each drive applied at this SYNC (its RPDO), now — not at the drive's next
  // advance(), which would hold the previous period's torque over this step (one period late).
  for (std::size_t j = 0; j < drives.size(); ++j) plant_.set_drive_torque(j, drives[j]->torque_Nm());
  std::uint64_t n = 0;
  while (sync_base_ + steps_ < syncs) {
    plant_.step(period_s_);
    ++steps_;
    ++n;
    tracker_.record(plant_);
  }
  max_per_update_ = std::max(max_per_update_, n);
}

}  // namespace ilcan::sim
