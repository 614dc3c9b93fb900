#include "ilcan/sim/imu_node.hpp"

#include <cmath>
#include <numbers>
#include <stdexcept>

namespace ilcan::sim {

namespace {

DeviceConfig make_device_config(const ImuConfig& c) {
  DeviceConfig d;
  d.node_id = c.node_id;
  d.iface = c.iface;
  d.device_type = 0;
  d.device_name = c.device_name;
  d.identity = c.identity;
  d.heartbeat_ms = c.heartbeat_ms;
  d.sdo_timeout_ns = c.sdo_timeout_ns;
  using std::begin, std::end;
  d.tpdo[0] = PdoDefault{true, 0, 1, 0, {begin(imu_pdo::kTpdo1), end(imu_pdo::kTpdo1)}};
  d.tpdo[1] = PdoDefault{true, 0, 1, 0, {begin(imu_pdo::kTpdo2), end(imu_pdo::kTpdo2)}};
  return d;
}

std::int16_t to_lsb(double v) noexcept {
  if (!std::isfinite(v)) return 0;
  if (v >= 32767.0) return 32767;
  if (v <= -32768.0) return -32768;
  return static_cast<std::int16_t>(std::lround(v));
}

}  // namespace

ImuNode::ImuNode(drivers::CanBus& bus, const ImuConfig& config, ImuSource* source)
    : config_(config),
      own_source_(source == nullptr ? std::make_unique<ConstantImuSource>() : nullptr),
      source_(source == nullptr ? own_source_.get() : source),
      device_(bus, make_device_config(config), *this) {
  const auto positive = [](double v) { return std::isfinite(v) && v > 0.0; };
  if (!positive(config_.accel_scale_mg) || !positive(config_.gyro_scale_dps)) {
    throw std::invalid_argument("ImuConfig (node " + std::to_string(config_.node_id) +
                                "): expected accel_scale_mg and gyro_scale_dps > 0, found " +
                                std::to_string(config_.accel_scale_mg) + " and " +
                                std::to_string(config_.gyro_scale_dps));
  }
  using A = Access;
  using T = DataType;
  ObjectDictionary& od = device_.od();
  namespace co = drivers::canopen;
  od.add(ObjectSpec(co::kImuAcceleration, 0, T::kUnsigned8, A::kConst, "accelerometer entries")
             .init(3));
  od.add(ObjectSpec(co::kImuAngularRate, 0, T::kUnsigned8, A::kConst, "gyroscope entries").init(3));
  for (std::uint8_t i = 0; i < 3; ++i) {
    static constexpr const char* kAxis[] = {"x", "y", "z"};
    const auto sub = static_cast<std::uint8_t>(i + 1);
    accel_[i] = od.add(ObjectSpec(co::kImuAcceleration, sub, T::kInteger16, A::kReadOnly,
                                  std::string("accelerometer ") + kAxis[i] + " [LSB]")
                           .map());
    gyro_[i] = od.add(ObjectSpec(co::kImuAngularRate, sub, T::kInteger16, A::kReadOnly,
                                 std::string("gyroscope ") + kAxis[i] + " [LSB]")
                          .map());
  }
  counter_obj_ = od.add(
      ObjectSpec(co::kImuSampleCounter, 0, T::kUnsigned16, A::kReadOnly, "sample counter").map());
  od.add(ObjectSpec(kImuScales, 0, T::kUnsigned8, A::kConst, "scales entries").init(2));
  od.add(ObjectSpec(kImuScales, 1, T::kReal32, A::kConst, "accelerometer scale [mg/LSB]")
             .init_real(static_cast<float>(config_.accel_scale_mg)));
  od.add(ObjectSpec(kImuScales, 2, T::kReal32, A::kConst, "gyroscope scale [deg/s per LSB]")
             .init_real(static_cast<float>(config_.gyro_scale_dps)));
  device_.finish_configuration();
}

ImuNode::~ImuNode() = default;

std::int16_t ImuNode::accel_lsb(double f_m_s2) const noexcept {
  return to_lsb(f_m_s2 / (config_.accel_scale_mg * 1e-3 * kStandardGravity));
}

std::int16_t ImuNode::gyro_lsb(double w_rad_s) const noexcept {
  return to_lsb(w_rad_s * (180.0 / std::numbers::pi) / config_.gyro_scale_dps);
}

void ImuNode::reset_application(std::int64_t /*now_ns*/) noexcept { counter_ = 0; }

bool ImuNode::before_tpdo(std::int64_t now_ns) noexcept {
  if (stopped_) return false;
  Vec3 f_S{};
  Vec3 w_S{};
  source_->sample(now_ns, f_S, w_S);
  ObjectDictionary& od = device_.od();
  for (std::size_t i = 0; i < 3; ++i) {
    od.set(accel_[i], accel_lsb(f_S[i]));
    od.set(gyro_[i], gyro_lsb(w_S[i]));
  }
  od.set(counter_obj_, counter_);
  ++counter_;
  if (skip_ > 0) {
    --skip_;
    return false;
  }
  return true;
}

}  // namespace ilcan::sim
