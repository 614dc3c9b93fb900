// ilcan trace decode --config C FILE — every frame of a trace as named signals in physical
// units (the same names as config/ilcan.dbc), one CSV row per signal.
#include <array>
#include <charconv>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <string>
#include <string_view>
#include <vector>

#include "commands.hpp"
#include "trace_buses.hpp"
#include "trace_time_steps.hpp"
#include "ilcan/config/robot_config.hpp"
#include "ilcan/drivers/candump_log.hpp"
#include "ilcan/drivers/emcy.hpp"
#include "ilcan/drivers/pdo.hpp"
#include "ilcan/drivers/trace_formats.hpp"
#include "ilcan/rt/frame_directory.hpp"

namespace ilcan::app {
namespace {

namespace co = drivers::canopen;

//! printf's %09u of v < 10^9 at o.
void put_nine_digits(char* o, std::uint32_t v) {
  static constexpr std::array<char, 200> kPairs = [] {
    std::array<char, 200> t{};
    for (std::size_t i = 0; i < 100; ++i) {
      t[2 * i] = static_cast<char>('0' + i / 10);
      t[2 * i + 1] = static_cast<char>('0' + i % 10);
    }
    return t;
  }();
  v %= 1'000'000'000U;
  for (int i = 7; i >= 1; i -= 2) {
    std::memcpy(o + i, &kPairs[2 * (v % 100)], 2);
    v /= 100;
  }
  o[0] = static_cast<char>('0' + v);
}

struct DecodeOptions {
  std::string config;
  std::string file;
  std::string bus_map;
  std::string out;
};

//! The CSV through one large buffer: rows are formatted by hand (std::to_chars, which is
//! printf's %.10g for doubles), not by fprintf, which cost 9 in 10 of the time.
class CsvOut {
 public:
  CsvOut(std::FILE* f, std::string name) : f_(f), name_(std::move(name)), buf_(kSize) {}
  //! Room for n more bytes.
  char* room(std::size_t n) {
    if (used_ + n > buf_.size()) flush();
    return buf_.data() + used_;
  }
  void done(const char* end) { used_ = static_cast<std::size_t>(end - buf_.data()); }
  void flush() {
    if (used_ > 0 && std::fwrite(buf_.data(), 1, used_, f_) != used_)
      throw UserError(name_ + ": write failed");
    used_ = 0;
  }

 private:
  static constexpr std::size_t kSize = std::size_t{1} << 20U;
  std::FILE* f_;
  std::string name_;
  std::vector<char> buf_;
  std::size_t used_ = 0;
};

char* put(char* o, std::string_view s) {
  std::memcpy(o, s.data(), s.size());
  return o + s.size();
}

//! printf's %03X.
char* put_hex_id(char* o, std::uint32_t id) {
  constexpr std::string_view kDigits = "0123456789ABCDEF";
  int n = 3;
  while (n < 8 && (id >> (4 * n)) != 0) ++n;
  for (int i = n - 1; i >= 0; --i) *o++ = kDigits[(id >> (4 * i)) & 0xFU];
  return o;
}

//! %.10g of v: integers (every signal but torques and the IMU's) exactly, others to_chars.
char* put_value(char* o, double v) {
  if (v == std::trunc(v) && std::fabs(v) < 1e10 && !(v == 0 && std::signbit(v)))
    return std::to_chars(o, o + 32, static_cast<long long>(v)).ptr;
  return std::to_chars(o, o + 32, v, std::chars_format::general, 10).ptr;
}

//! %.10g of n * 0.1 for a 16-bit n: the decimal of n / 10 (n * 0.1 is within 1e-16 of it,
//! far inside 10 significant digits), without to_chars' general path.
char* put_tenths(char* o, int n) {
  if (n < 0) {
    *o++ = '-';
    n = -n;
  }
  o = std::to_chars(o, o + 8, n / 10).ptr;
  if (n % 10 != 0) {
    *o++ = '.';
    *o++ = static_cast<char>('0' + n % 10);
  }
  return o;
}

//! One frame's rows: "time,iface,id,message," then "signal,value" per signal.
class Rows {
 public:
  Rows(CsvOut& out, std::string_view head, std::string_view msg)
      : out_(out), head_(head), msg_(msg) {}
  void row(std::string_view signal, double v) {
    char* o = start(signal);
    o = put_value(o, v);
    *o++ = '\n';
    out_.done(o);
  }
  //! A signal of 0.1 units (torques): n * 0.1.
  void tenths(std::string_view signal, int n) {
    char* o = start(signal);
    o = put_tenths(o, n);
    *o++ = '\n';
    out_.done(o);
  }

 private:
  char* start(std::string_view signal) {
    char* o = out_.room(head_.size() + msg_.size() + signal.size() + 40);
    o = put(o, head_);
    o = put(o, msg_);
    *o++ = ',';
    o = put(o, signal);
    *o++ = ',';
    return o;
  }
  CsvOut& out_;
  std::string_view head_;
  std::string_view msg_;
};

//! Message names with the device suffix ("TPDO1_J1", "Heartbeat_IMU"), per device.
struct MessageNames {
  explicit MessageNames(const config::RobotConfig& cfg) {
    for (const auto& j : cfg.joints) {
      std::string n = j.name;
      for (char& c : n) c = static_cast<char>(std::toupper(static_cast<unsigned char>(c)));
      suffix.push_back("_" + n);
    }
    suffix.emplace_back("_IMU");
    suffix.emplace_back();  // kNoDevice
    for (const char* m : {"TPDO1", "RPDO1", "TPDO2", "Heartbeat", "EMCY"}) {
      auto& v = names.emplace_back();
      for (const auto& s : suffix) v.push_back(m + s);
    }
  }
  //! kind: 0 TPDO1, 1 RPDO1, 2 TPDO2, 3 Heartbeat, 4 EMCY.
  [[nodiscard]] std::string_view get(int kind, std::uint8_t device, std::size_t joints) const {
    const std::size_t i = device == rt::kImuDevice ? joints : device < joints ? device : joints + 1;
    return names[static_cast<std::size_t>(kind)][i];
  }
  std::vector<std::string> suffix;
  std::vector<std::vector<std::string>> names;
};

void run_decode(const DecodeOptions& o) {
  const config::RobotConfig cfg = config::load_robot_config(o.config);
  const rt::FrameDirectory dir = rt::make_frame_directory(cfg);
  // Trace interface → configured bus: --bus names them in configuration order, else by name.
  const std::vector<std::string> names = trace_bus_names(cfg, o.bus_map, o.config);
  const MessageNames messages(cfg);
  const std::size_t nj = cfg.joints.size();

  std::FILE* file = o.out.empty() ? stdout : std::fopen(o.out.c_str(), "w");
  if (file == nullptr) throw UserError(o.out + ": cannot open for writing");
  CsvOut out(file, o.out.empty() ? "standard output" : o.out);
  {
    char* p = out.room(64);
    out.done(put(p, "time_s,iface,id,message,signal,value\n"));
  }
  std::size_t undecoded = 0;
  std::vector<std::size_t> bus_of;
  const auto batch = [&](const drivers::CandumpLog& log) {
    if (bus_of.size() != log.interfaces.size())
      bus_of = drivers::buses_of_interfaces(log.interfaces, names);
    std::array<char, 256> head{};  // "time,iface,0xIII,"
    for (const auto& e : log.entries) {
      if (e.kind != drivers::LogEntry::Kind::kFrame || e.frame.error()) continue;
      const drivers::CanFrame& f = e.frame;  // FD buses carry the same layouts
      const rt::FrameKey k = dir.lookup(bus_of[e.iface], f.id, f.extended());
      if (k.role == rt::FrameRole::kSync || k.role == rt::FrameRole::kSdoRequest ||
          k.role == rt::FrameRole::kSdoResponse)
        continue;  // no signals worth a row (SDO is a protocol, not a signal)
      // exact: seconds and nanoseconds as logged
      char* h = std::to_chars(head.data(), head.data() + 24, e.sec).ptr;
      *h++ = '.';
      put_nine_digits(h, e.nsec);
      h += 9;
      *h++ = ',';
      h = put(h, log.interfaces[e.iface].substr(0, 160));
      h = put(h, ",0x");
      h = put_hex_id(h, f.id & 0x1FFFFFFFU);
      *h++ = ',';
      const std::string_view hd(head.data(), static_cast<std::size_t>(h - head.data()));
      bool ok = true;
      switch (k.role) {
        case rt::FrameRole::kDriveTpdo1: {
          co::DriveTpdo1 p;
          ok = co::decode_drive_tpdo1(f, p) == co::PdoStatus::kOk;
          if (ok) {
            Rows r(out, hd, messages.get(0, k.device, nj));
            r.row("Statusword", p.statusword);
            r.row("PositionActual", p.position);
            r.tenths("TorqueActual", p.torque);
          }
          break;
        }
        case rt::FrameRole::kDriveRpdo1: {
          co::DriveRpdo1 p;
          ok = co::decode_drive_rpdo1(f, p) == co::PdoStatus::kOk;
          if (ok) {
            Rows r(out, hd, messages.get(1, k.device, nj));
            r.row("Controlword", p.controlword);
            r.tenths("TargetTorque", p.target_torque);
          }
          break;
        }
        case rt::FrameRole::kDriveTpdo2: {
          co::DriveTpdo2 p;
          ok = co::decode_drive_tpdo2(f, p) == co::PdoStatus::kOk;
          if (ok) Rows(out, hd, messages.get(2, k.device, nj)).row("VelocityActual", p.velocity);
          break;
        }
        case rt::FrameRole::kImuAccel:
        case rt::FrameRole::kImuGyro: {
          const bool acc = k.role == rt::FrameRole::kImuAccel;
          co::ImuTpdo p;
          ok = co::decode_imu_tpdo(f, p) == co::PdoStatus::kOk;
          if (ok) {
            const double lsb = acc ? cfg.imu->accel_lsb_mps2 : cfg.imu->gyro_lsb_rad_s;
            static constexpr std::string_view kAxes[2][3] = {{"GyrX", "GyrY", "GyrZ"},
                                                             {"AccX", "AccY", "AccZ"}};
            Rows r(out, hd, acc ? "IMU_Accel" : "IMU_Gyro");
            for (std::size_t i = 0; i < 3; ++i) r.row(kAxes[acc][i], p.xyz[i] * lsb);
            r.row("Counter", p.counter);
          }
          break;
        }
        case rt::FrameRole::kHeartbeat:
          ok = f.len == 1;
          if (ok) Rows(out, hd, messages.get(3, k.device, nj)).row("NmtState", f.data[0] & 0x7F);
          break;
        case rt::FrameRole::kEmcy:
          ok = f.len == 8;
          if (ok) {
            Rows r(out, hd, messages.get(4, k.device, nj));
            r.row("ErrorCode", f.data[0] | (f.data[1] << 8));
            r.row("ErrorRegister", f.data[2]);
          }
          break;
        case rt::FrameRole::kNmt:
          ok = f.len == 2;
          if (ok) {
            Rows r(out, hd, "NMT");
            r.row("Command", f.data[0]);
            r.row("Node", f.data[1]);
          }
          break;
        default:  // unknown, another COB-ID of a device, a foreign node, the master's heartbeat
          ok = false;
          break;
      }
      if (!ok) ++undecoded;
    }
  };
  const drivers::CandumpLog log = drivers::stream_trace_file(o.file, batch);
  out.flush();
  if (file != stdout && std::fclose(file) != 0) throw UserError(o.out + ": write failed");
  if (file == stdout && std::fflush(stdout) != 0) throw UserError("standard output: write failed");
  if (undecoded > 0)
    std::fprintf(stderr, "ilcan: %s: %zu frame(s) not part of %s or of the wrong length\n",
                 o.file.c_str(), undecoded, o.config.c_str());
  // The rows keep the file's order; a reader of the CSV should know that time steps back.
  const std::string steps = time_steps_warning(o.file, log.time_steps);
  if (!steps.empty()) std::fprintf(stderr, "ilcan: %s", steps.c_str());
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
