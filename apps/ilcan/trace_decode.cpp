// ilcan trace decode --config C FILE — every frame of a trace as named signals in physical
// units (the same names as config/ilcan.dbc), one CSV row per signal.
#include <cstdio>
#include <string>
#include <vector>

#include "commands.hpp"
#include "trace_buses.hpp"
#include "ilcan/config/robot_config.hpp"
#include "ilcan/drivers/candump_log.hpp"
#include "ilcan/drivers/emcy.hpp"
#include "ilcan/drivers/pdo.hpp"
#include "ilcan/drivers/trace_formats.hpp"
#include "ilcan/rt/frame_directory.hpp"

namespace ilcan::app {
namespace {

namespace co = drivers::canopen;

struct DecodeOptions {
  std::string config;
  std::string file;
  std::string bus_map;
  std::string out;
};

void run_decode(const DecodeOptions& o) {
  const config::RobotConfig cfg = config::load_robot_config(o.config);
  const rt::FrameDirectory dir = rt::make_frame_directory(cfg);
  const drivers::CandumpLog log = drivers::read_trace_file(o.file);
  // Trace interface → configured bus: --bus names them in configuration order, else by name.
  const std::vector<std::string> names = trace_bus_names(cfg, o.bus_map, o.config);
  const std::vector<std::size_t> bus_of = drivers::buses_of_interfaces(log.interfaces, names);

  std::FILE* out = o.out.empty() ? stdout : std::fopen(o.out.c_str(), "w");
  if (out == nullptr) throw UserError(o.out + ": cannot open for writing");
  std::fprintf(out, "time_s,iface,id,message,signal,value\n");
  std::size_t undecoded = 0;
  std::size_t line = 0;
  for (const auto& e : log.entries) {
    ++line;
    if (e.kind != drivers::LogEntry::Kind::kFrame || e.frame.error()) continue;
    const std::size_t b = bus_of[e.iface];
    const rt::FrameKey k = dir.lookup(b, e.frame.id, e.frame.extended());
    const std::string dev = k.device == rt::kImuDevice ? "IMU"
                            : k.device < cfg.joints.size()
                                ? [&] {
                                    std::string n = cfg.joints[k.device].name;
                                    for (char& c : n) c = static_cast<char>(std::toupper(c));
                                    return n;
                                  }()
                                : "";
    char t[32];  // exact: seconds and nanoseconds as logged
    std::snprintf(t, sizeof t, "%llu.%09u", static_cast<unsigned long long>(e.sec), e.nsec);
    auto row = [&](const char* msg, const char* sig, double v) {
      std::fprintf(out, "%s,%s,0x%03X,%s%s%s,%s,%.10g\n", t, log.interfaces[e.iface].c_str(),
                   e.frame.id, msg, dev.empty() ? "" : "_", dev.c_str(), sig, v);
    };
    const drivers::CanFrame& f = e.frame;  // FD buses carry the same layouts
    bool ok = true;
    switch (k.role) {
      case rt::FrameRole::kDriveTpdo1: {
        co::DriveTpdo1 p;
        ok = co::decode_drive_tpdo1(f, p) == co::PdoStatus::kOk;
        if (ok) {
          row("TPDO1", "Statusword", p.statusword);
          row("TPDO1", "PositionActual", p.position);
          row("TPDO1", "TorqueActual", p.torque * 0.1);
        }
        break;
      }
      case rt::FrameRole::kDriveRpdo1: {
        co::DriveRpdo1 p;
        ok = co::decode_drive_rpdo1(f, p) == co::PdoStatus::kOk;
        if (ok) {
          row("RPDO1", "Controlword", p.controlword);
          row("RPDO1", "TargetTorque", p.target_torque * 0.1);
        }
        break;
      }
      case rt::FrameRole::kDriveTpdo2: {
        co::DriveTpdo2 p;
        ok = co::decode_drive_tpdo2(f, p) == co::PdoStatus::kOk;
        if (ok) row("TPDO2", "VelocityActual", p.velocity);
        break;
      }
      case rt::FrameRole::kImuAccel:
      case rt::FrameRole::kImuGyro: {
        const bool acc = k.role == rt::FrameRole::kImuAccel;
        co::ImuTpdo p;
        ok = co::decode_imu_tpdo(f, p) == co::PdoStatus::kOk;
        if (ok) {
          const double lsb = acc ? cfg.imu->accel_lsb_mps2 : cfg.imu->gyro_lsb_rad_s;
          const char* names3[2][3] = {{"GyrX", "GyrY", "GyrZ"}, {"AccX", "AccY", "AccZ"}};
          const char* msg = acc ? "IMU_Accel" : "IMU_Gyro";
          std::fprintf(out, "%s,%s,0x%03X,%s,%s,%.10g\n", t, log.interfaces[e.iface].c_str(),
                       e.frame.id, msg, names3[acc][0], p.xyz[0] * lsb);
          std::fprintf(out, "%s,%s,0x%03X,%s,%s,%.10g\n", t, log.interfaces[e.iface].c_str(),
                       e.frame.id, msg, names3[acc][1], p.xyz[1] * lsb);
          std::fprintf(out, "%s,%s,0x%03X,%s,%s,%.10g\n", t, log.interfaces[e.iface].c_str(),
                       e.frame.id, msg, names3[acc][2], p.xyz[2] * lsb);
          std::fprintf(out, "%s,%s,0x%03X,%s,%s,%u\n", t, log.interfaces[e.iface].c_str(),
                       e.frame.id, msg, "Counter", p.counter);
        }
        break;
      }
      case rt::FrameRole::kHeartbeat:
        ok = f.len == 1;
        if (ok) row("Heartbeat", "NmtState", f.data[0] & 0x7F);
        break;
      case rt::FrameRole::kEmcy:
        ok = f.len == 8;
        if (ok) {
          row("EMCY", "ErrorCode", f.data[0] | (f.data[1] << 8));
          row("EMCY", "ErrorRegister", f.data[2]);
        }
        break;
      case rt::FrameRole::kNmt:
        ok = f.len == 2;
        if (ok) {
          std::fprintf(out, "%s,%s,0x000,NMT,Command,%u\n", t, log.interfaces[e.iface].c_str(),
                       f.data[0]);
          std::fprintf(out, "%s,%s,0x000,NMT,Node,%u\n", t, log.interfaces[e.iface].c_str(),
                       f.data[1]);
        }
        break;
      case rt::FrameRole::kSync:
      case rt::FrameRole::kSdoRequest:
      case rt::FrameRole::kSdoResponse:
        break;  // no signals worth a row (SDO is a protocol, not a signal)
      case rt::FrameRole::kUnknown:
      case rt::FrameRole::kMasterHeartbeat:
      case rt::FrameRole::kDeviceOther:
      case rt::FrameRole::kForeignNode:
        ok = false;
        break;
    }
    if (!ok) ++undecoded;
  }
  if (out != stdout && std::fclose(out) != 0) throw UserError(o.out + ": write failed");
  if (undecoded > 0)
    std::fprintf(stderr, "ilcan: %s: %zu frame(s) not part of %s or of the wrong length\n",
                 o.file.c_str(), undecoded, o.config.c_str());
}

}  // namespace

void add_trace_decode_command(CLI::App& trace) {
  static DecodeOptions o;
  auto* cmd = trace.add_subcommand(
      "decode",
      "Decode every PDO, heartbeat, EMCY and NMT frame of a trace with a robot configuration into "
      "signals in physical units, as CSV (time_s,iface,id,message,signal,value). Names follow "
      "config/ilcan.dbc; torques in % of rated torque, positions in encoder counts, IMU in m/s^2 "
      "and rad/s.");
  cmd->add_option("file", o.file, "trace file (candump log, .asc or .trc)")->required()->check(CLI::ExistingFile);
  cmd->add_option("-c,--config", o.config, "robot configuration YAML")
      ->required()
      ->check(CLI::ExistingFile);
  cmd->add_option("--bus", o.bus_map,
                  "trace interfaces of the configured buses, in configuration order "
                  "(e.g. vcan0,vcan1,vcan2); default: the configured interface names");
  cmd->add_option("-o,--output", o.out, "write the CSV here instead of standard output");
  cmd->callback([] { run_decode(o); });
}

}  // namespace ilcan::app
