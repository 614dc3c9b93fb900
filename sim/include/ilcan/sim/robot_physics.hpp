// The physics of the virtual robot, bound to its CANopen devices: the true elastic-joint plant
// (eq. 1, seeded mismatch from the nominal configuration), one PlantMotor per drive, the IMU
// source (eq. 41 with noise and bias) and the ground-truth tracker.
//
// Timing: the plant advances in whole control periods, driven by SYNC. At SYNC k every device
// samples its TPDOs (the state at t_k) and the drives apply the torque commanded before SYNC k
// (canopen_device.hpp); once every drive and the IMU have seen SYNC k, update() steps the plant
// by one period with those torques, so the TPDOs of SYNC k+1 carry the state at t_k + T, and
// records the tracker. Several SYNCs counted since the last update (a loop that let the devices
// answer a backlog at once) step the plant several periods with the torques of the last one;
// the devices handle one SYNC per step so that a loop stepping them back to back avoids that
// (ilcan sim after a stall), and max_steps_per_update() tells whether it happened. Without
// SYNC the physics stands still (a paused simulation). Brakes: a
// joint's holding brake is engaged whenever its drive is not in operation enabled (and not
// braking in quick stop active), as on a real arm; so the robot does not fall while the
// controller boots the drives, and a stop leaves it held. A drive in quick stop active whose
// ramp is over holds its motor at rest: that too is the brake (an ideal zero-speed hold; before
// stop 26 the motor coasted there, wound by the elastic link).
//
// Configure time: the constructor allocates and throws. update() is noexcept, allocation-free.
#pragma once

#include <cstdint>
#include <memory>
#include <optional>
#include <span>
#include <vector>

#include "ilcan/config/robot_config.hpp"
#include "ilcan/model/robot_model.hpp"
#include "ilcan/sim/drive_emulator.hpp"
#include "ilcan/sim/imu_node.hpp"
#include "ilcan/sim/plant.hpp"
#include "ilcan/sim/realism.hpp"
#include "ilcan/sim/sensors.hpp"

namespace ilcan::sim {

//! The home posture of the default robot: tool pointing down, TCP at (0.89, 0, 1.295) m.
[[nodiscard]] JointVector home_posture() noexcept;

//! How the physics is built.
struct PhysicsOptions {
  std::uint64_t seed = 1;         //!< selects the true robot (and, by default, the noise)
  //! Selects the sensor noise draws (IMU noise and bias, tracker noise); default: seed. A study
  //! gives every run its own so that noise does not repeat from iteration to iteration.
  std::optional<std::uint64_t> noise_seed;
  double mismatch_scale = 1.0;    //!< true vs nominal, see true_params (0 = nominal robot)
  //! How real the virtual robot is (realism.hpp). The library's default is `paper` (the
  //! virtual robot every test was written against); the CLI's and the study's is `real`.
  Realism realism = Realism::kPaper;
  //! Effects of the preset switched off (realism.hpp, realism_effects(); `--realism-off`).
  std::vector<std::string> realism_off;
  ImuNoise imu_noise{};           //!< IMU noise and bias (ImuNoise::none() for an ideal IMU)
  TrackerOptions tracker{};       //!< tracker resolution, noise, capacity
  std::optional<JointVector> initial_q_l;  //!< start posture [rad], at rest (default: home)
  //! Start at rest with these motor angles θ_m [rad, motor side] instead (a tables file's first
  //! reference q̄_md(0)): the load posture is solved for (set_equilibrium_at_motor). Not
  //! together with initial_q_l.
  std::optional<JointVector> initial_q_m;
};

//! Puts the plant at rest at the load posture q_l whose equilibrium has the motor angles
//! q_m [rad, motor side] — θ_m = N (q_l + K_J⁻¹ G(q_l)) = q_m, the spring deflection holding
//! gravity (and the payload) of the plant's own, true parameters — and returns that q_l [rad].
//! Fixed point q_l ← q_l + (q_m − θ_m(q_l)) / N from q_l = q_m / N, one set_equilibrium per
//! step: the error shrinks by ≈ ‖K_J⁻¹ ∂G/∂q‖ per step (stiff joints: a few steps to 1e-12).
//! @throws std::invalid_argument when some joint's |θ_m − q_m| is still above tol_rad after
//! max_iterations (a spring too soft to hold that posture), naming the joint and the residual.
JointVector set_equilibrium_at_motor(ElasticPlant& plant, const JointVector& q_m,
                                     double tol_rad = 1e-10, int max_iterations = 100);

//! The true robot's rigid-body model of a preset: the URDF with the configuration's tool (if
//! the preset uses it) perturbed within the preset's tolerance and every joint origin moved by
//! U(±kinematic_error·s) per coordinate, drawn from seed (a generator of its own, so the plant
//! parameters of true_params stay the same draw). With a zero scale or `ideal`, the nominal.
[[nodiscard]] model::RobotModel true_model(const config::RobotConfig& cfg, std::uint64_t seed,
                                           double mismatch_scale, const RealismOptions& realism);

class RobotPhysics {
 public:
  //! @throws std::invalid_argument for a bad configuration (as nominal_params, RobotModel).
  RobotPhysics(const config::RobotConfig& cfg, const PhysicsOptions& options);
  RobotPhysics(const RobotPhysics&) = delete;
  RobotPhysics& operator=(const RobotPhysics&) = delete;
  ~RobotPhysics();

  //! The motor behind drive j (j < kJoints); give it to the DriveEmulator.
  [[nodiscard]] MotorModel* motor(std::size_t j) noexcept { return motors_[j].get(); }
  //! The IMU node's source.
  [[nodiscard]] ImuSource* imu_source() noexcept { return &imu_; }

  //! Call after the devices stepped: sets the brakes from the drive states and steps the plant
  //! once per SYNC (see the file comment). drives.size() must be kJoints; imu may be null.
  void update(std::span<DriveEmulator* const> drives, ImuNode* imu) noexcept;

  [[nodiscard]] ElasticPlant& plant() noexcept { return plant_; }
  [[nodiscard]] TcpTracker& tracker() noexcept { return tracker_; }
  [[nodiscard]] const model::RobotModel& model() const noexcept { return model_; }
  [[nodiscard]] const PlantParams& true_params() const noexcept { return plant_.params(); }
  [[nodiscard]] std::uint64_t steps() const noexcept { return steps_; }  //!< plant periods run
  //! Most plant periods one update() ran (1 when every SYNC got its own update).
  [[nodiscard]] std::uint64_t max_steps_per_update() const noexcept { return max_per_update_; }

 private:
  model::RobotModel model_;
  double period_s_;
  ElasticPlant plant_;
  std::vector<std::unique_ptr<PlantMotor>> motors_;
  PlantImuSource imu_;
  TcpTracker tracker_;
  std::uint64_t steps_ = 0;
  std::uint64_t max_per_update_ = 0;
  std::uint64_t sync_base_ = 0;  //!< min SYNC count when the first update saw the devices
  bool based_ = false;
};

}  // namespace ilcan::sim
