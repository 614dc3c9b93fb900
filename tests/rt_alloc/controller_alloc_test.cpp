// No allocation in Controller::cycle(): after the SDO boot and the constructor (configure
// time), 120 000 lockstep cycles against the virtual robot (DeviceRig with the elastic plant,
// drive emulators and IMU) — enable, settle, play a 100 000-sample table, hold, disable
// operation, disable voltage, NMT stop; and a run cut by an immediate stop whose quick stop
// ramps for many cycles (the standstill watch of kQuickStop). The counter is armed only around
// controller.cycle(); the simulator's allocations over the same run are counted separately and
// must be zero as well.
#include <gtest/gtest.h>

#include <cmath>
#include <numbers>
#include <string>

#include "ilcan/config/robot_config.hpp"
#include "ilcan/control/tables.hpp"
#include "ilcan/drivers/sdo_runner.hpp"
#include "ilcan/model/dynamics.hpp"
#include "ilcan/model/robot_model.hpp"
#include "ilcan/rt/controller.hpp"
#include "ilcan/rt/device_boot.hpp"
#include "ilcan/sim/device_rig.hpp"
#include "ilcan/sim/robot_physics.hpp"

#include "alloc_counter.hpp"

using namespace ilcan;
namespace co = drivers::canopen;

namespace ilcan::test {
// A slow periodic gravity-compensated move around the home posture: q_l = q_home + a·(1 −
// cos(2π t/T))/2 on every joint; motor reference N (q_l + K⁻¹ G), feedforward G/N.
control::Tables periodic_move(const config::RobotConfig& cfg, std::size_t samples) {
  control::TablesHeader h;
  h.robot = cfg.robot;
  h.trajectory = "periodic-move";
  h.sample_period_s = static_cast<double>(cfg.control_period_us) * 1e-6;
  h.joints = cfg.joints.size();
  h.samples = samples;
  control::Tables t = control::Tables::zeros(h);
  const model::RobotModel m = model::RobotModel::from_config(cfg);
  model::ModelWorkspace ws(m);
  for (std::size_t j = 0; j < samples; ++j) {
    const double ts = static_cast<double>(j) * h.sample_period_s;
    const double s = 0.5 * (1.0 - std::cos(2.0 * std::numbers::pi * ts / 4.0));
    const model::JointVector q = sim::home_posture() + model::JointVector::Constant(0.05 * s);
    const model::JointVector G = model::gravity_torque(m, ws, q);
    for (std::size_t i = 0; i < h.joints; ++i) {
      const auto& jc = cfg.joints[i];
      const int ii = static_cast<int>(i);
      t.reference_rad[t.at(j, i)] = jc.gear_ratio * (q(ii) + G(ii) / jc.elastic.stiffness);
      t.feedforward_Nm[t.at(j, i)] = G(ii) / jc.gear_ratio;
    }
  }
  return t;
}
}  // namespace ilcan::test
using ilcan::test::periodic_move;

namespace {

TEST(RtAlloc, ControllerCycleAllocatesNothingOverAWholeLockstepRun) {
  const auto cfg =
      config::load_robot_config(std::string(ILCAN_SOURCE_DIR) + "/config/default.yaml");
  constexpr std::size_t kSamples = 100'000;
  const control::Tables tables = periodic_move(cfg, kSamples);
  sim::RigOptions ro;
  ro.physics = sim::PhysicsOptions{};
  ro.physics->initial_q_l = sim::home_posture();
  ro.physics->tracker.capacity = kSamples + 10'000;  // the tracker records into reserved rows
  sim::DeviceRig rig(cfg, ro);
  co::SdoRunner runner(rig.controller(),
                       co::sim_clock(rig.network(), [&](std::int64_t) { rig.step_devices(); }));
  rt::boot_devices(runner, cfg);
  rt::ControllerOptions o;
  o.final_hold_cycles = 5'000;
  rt::Controller ctl(cfg, tables, rig.controller(), {}, o);
  std::int64_t t = rig.network().now_ns();
  ctl.activate(t);

  std::uint64_t ctl_allocs = 0, sim_allocs = 0, played = 0;
  std::uint64_t a0 = test::allocations_so_far();
  while (!ctl.done() && ctl.cycles() < kSamples + 20'000) {
    t += 1'000'000;
    test::count_allocations(true);
    rig.run_until(t);
    test::count_allocations(false);
    const std::uint64_t a1 = test::allocations_so_far();
    sim_allocs += a1 - a0;
    test::count_allocations(true);
    const rt::CycleInfo info = ctl.cycle(t);
    test::count_allocations(false);
    a0 = test::allocations_so_far();
    ctl_allocs += a0 - a1;
    played += info.playing ? 1 : 0;
  }
  EXPECT_EQ(ctl_allocs, 0U);
  EXPECT_EQ(sim_allocs, 0U);
  ASSERT_TRUE(ctl.done());
  EXPECT_TRUE(ctl.completed()) << rt::describe(ctl.reason(), cfg);
  EXPECT_GE(ctl.cycles(), 100'000U);
  EXPECT_GE(played, kSamples);
  EXPECT_EQ(rig.physics()->tracker().dropped(), 0U);
}

TEST(RtAlloc, ControllerCycleAllocatesNothingThroughAQuickStopRamp) {
  auto cfg = config::load_robot_config(std::string(ILCAN_SOURCE_DIR) + "/config/default.yaml");
  for (auto& jc : cfg.joints) {  // a slow ramp that stays in quick stop active: many cycles
    jc.quick_stop.option = 5;
    jc.quick_stop.torque_slope_permille_s = 2000;
  }
  const control::Tables tables = periodic_move(cfg, 3000);
  sim::RigOptions ro;
  ro.physics = sim::PhysicsOptions{};
  ro.physics->initial_q_l = sim::home_posture();
  ro.physics->tracker.capacity = 20'000;
  sim::DeviceRig rig(cfg, ro);
  co::SdoRunner runner(rig.controller(),
                       co::sim_clock(rig.network(), [&](std::int64_t) { rig.step_devices(); }));
  rt::boot_devices(runner, cfg);
  rt::Controller ctl(cfg, tables, rig.controller(), {}, {});
  std::int64_t t = rig.network().now_ns();
  ctl.activate(t);
  std::uint64_t allocs = 0, quick_stop = 0;
  while (!ctl.done() && ctl.cycles() < 10'000) {
    t += 1'000'000;
    rig.run_until(t);
    if (ctl.cycles() == 1500) ctl.request_immediate_stop();  // mid-move
    const std::uint64_t a0 = test::allocations_so_far();
    test::count_allocations(true);
    const rt::CycleInfo info = ctl.cycle(t);
    test::count_allocations(false);
    allocs += test::allocations_so_far() - a0;
    quick_stop += info.phase == rt::Phase::kQuickStop ? 1 : 0;
  }
  EXPECT_EQ(allocs, 0U);
  ASSERT_TRUE(ctl.done());
  EXPECT_GT(quick_stop, 10U) << "the ramp was waited for";
}

}  // namespace
