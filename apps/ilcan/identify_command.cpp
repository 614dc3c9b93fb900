// ilcan identify — least-squares identification of the tool and the motor-side joint
// parameters from one run's trace (identification/identify.hpp does the work; this file only
// parses, prints and writes).
#include <cstdio>
#include <filesystem>
#include <string>

#include "commands.hpp"
#include "ilcan/config/robot_config.hpp"
#include "ilcan/io/atomic_file.hpp"
#include "ilcan/estimation/trace_samples.hpp"
#include "ilcan/identification/identify.hpp"
#include "ilcan/model/robot_model.hpp"

namespace ilcan::app {

void add_identify_command(CLI::App& app) {
  auto* cmd = app.add_subcommand(
      "identify",
      "Identifies the tool (mass, centre of mass, inertia) and each joint's motor-side inertia "
      "and viscous and Coulomb friction by least squares from a run's trace (motor positions "
      "and torques only), prints every value with its 95 % confidence, and writes a "
      "configuration variant (base: the configuration, plus the identified values) atomically.");
  struct Args {
    std::string config = "config/default.yaml", trace, out, bus;
    double cutoff_hz = 0;
    std::uint32_t time_scale = 1;
  };
  auto a = std::make_shared<Args>();
  cmd->add_option("--config", a->config, "Robot configuration (YAML)")->capture_default_str();
  cmd->add_option("--trace", a->trace, "candump -l trace of a run")->required();
  cmd->add_option("--out", a->out, "Configuration variant to write (YAML)");
  cmd->add_option("--bus", a->bus,
                  "Interface names of the configured buses in the trace, in order (vcan0,...)");
  cmd->add_option("--cutoff", a->cutoff_hz,
                  "Low-pass of the signals [Hz] (default: half the lowest anti-resonance)")
      ->check(CLI::Range(0.1, 200.0));
  cmd->add_option("--time-scale", a->time_scale, "the run was in slow motion (see ilcan learn)")
      ->capture_default_str()
      ->check(CLI::Range(1, 100));
  cmd->callback([a] {
    if (!a->out.empty()) {
      try {
        io::refuse_output_over_input("--out", a->out,
                                          {{"--config", a->config}, {"--trace", a->trace}});
      } catch (const std::invalid_argument& e) {
        throw UserError(e.what());
      }
    }
    const auto cfg = config::load_robot_config(a->config);
    const auto robot = model::RobotModel::from_config(cfg);
    estimation::TraceOptions to;
    to.time_scale = a->time_scale;
    for (std::size_t p = 0, q; p < a->bus.size(); p = q + 1) {
      q = a->bus.find(',', p);
      if (q == std::string::npos) q = a->bus.size();
      if (q > p) to.bus_interfaces.push_back(a->bus.substr(p, q - p));
    }
    const auto trace = estimation::read_trace(cfg, a->trace, to);
    identification::IdentifyOptions io;
    io.cutoff_hz = a->cutoff_hz;
    identification::Identification id;
    try {
      id = identification::identify(cfg, robot, trace, io);
    } catch (const std::runtime_error& e) {
      throw UserError(a->trace + ": " + e.what());
    }
    std::printf("%s", identification::describe(id, cfg).c_str());
    if (a->out.empty()) return;
    namespace fs = std::filesystem;
    const fs::path out_dir = fs::absolute(a->out).parent_path();
    const std::string base =
        fs::relative(fs::absolute(a->config), out_dir).lexically_normal().string();
    io::write_file_atomically(a->out, identification::variant_yaml(id, cfg, base));
    std::printf("wrote %s (base: %s)\n", a->out.c_str(), base.c_str());
  });
}

}  // namespace ilcan::app
