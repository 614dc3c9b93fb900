// The bus side of the virtual robot, built from a robot configuration: a SimNetwork with the
// configured buses (names, bit rates, CAN FD), one CiA 402 drive emulator per joint on its bus
// with its node id, encoder resolution and rated torque, the IMU node, and a controller port
// attached to every bus. With RigOptions::physics the drives turn the joints of the elastic
// plant and the IMU measures it (robot_physics.hpp: the virtual robot); without, each drive
// turns a first-order motor with the joint's motor inertia plus the reflected load inertia
// M_n/N² and the IMU reads gravity at rest (bus-level tests that need no robot).
//
// Configure time: the constructor allocates and throws. step() is noexcept and allocation-free.
#pragma once

#include <cstdint>
#include <memory>
#include <optional>
#include <vector>

#include "ilcan/config/robot_config.hpp"
#include "ilcan/drivers/sim_bus.hpp"
#include "ilcan/sim/drive_emulator.hpp"
#include "ilcan/sim/imu_node.hpp"
#include "ilcan/sim/robot_physics.hpp"

namespace ilcan::sim {

//! How the rig is built.
struct RigOptions {
  std::uint64_t seed = 1;              //!< SimNetwork seed (loss/error injection)
  double loss_probability = 0.0;       //!< per bus, see SimBusConfig
  double error_probability = 0.0;      //!< per bus, see SimBusConfig
  bool controller_tx_echo = true;      //!< the controller port sees its own frames (for traces)
  std::size_t controller_rx_capacity = 4096;  //!< controller receive ring [frames]
  std::optional<PhysicsOptions> physics;      //!< the virtual robot (else first-order motors)
};

class DeviceRig {
 public:
  explicit DeviceRig(const config::RobotConfig& cfg, const RigOptions& options = {});
  ~DeviceRig();
  DeviceRig(const DeviceRig&) = delete;
  DeviceRig& operator=(const DeviceRig&) = delete;

  //! Runs buses and devices up to t_ns [ns] in steps of at most step_ns (devices are stepped
  //! after each bus advance, so answers go out within step_ns of a request).
  void run_until(std::int64_t t_ns, std::int64_t step_ns = 100'000) noexcept;
  //! Steps every device at the network's current time.
  void step_devices() noexcept;

  [[nodiscard]] drivers::SimNetwork& network() noexcept { return net_; }
  //! The controller's CanBus: interface b is configured bus b.
  [[nodiscard]] drivers::SimPort& controller() noexcept { return *controller_; }
  [[nodiscard]] DriveEmulator& drive(std::size_t j) noexcept { return *drives_[j]; }
  [[nodiscard]] std::size_t drive_count() const noexcept { return drives_.size(); }
  [[nodiscard]] ImuNode* imu() noexcept { return imu_.get(); }
  //! The virtual robot's physics, or null without RigOptions::physics.
  [[nodiscard]] RobotPhysics* physics() noexcept { return physics_.get(); }

 private:
  drivers::SimNetwork net_;
  drivers::SimPort* controller_ = nullptr;
  std::unique_ptr<RobotPhysics> physics_;
  std::vector<DriveEmulator*> drive_ptrs_;
  std::vector<std::unique_ptr<FirstOrderMotor>> motors_;
  std::vector<std::unique_ptr<DriveEmulator>> drives_;
  std::unique_ptr<ImuNode> imu_;
};

}  // namespace ilcan::sim
