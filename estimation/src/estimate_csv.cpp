// CSV writer of a load-side estimate. See estimate_csv.hpp.
#include "ilcan/estimation/estimate_csv.hpp"

#include <unistd.h>

#include <array>
#include <cerrno>
#include <charconv>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <stdexcept>
#include <string>

namespace ilcan::estimation {
namespace {

void append(std::string& line, double v) {
  std::array<char, 32> buf{};
  const auto res = std::to_chars(buf.data(), buf.data() + buf.size(), v);
  line.append(buf.data(), res.ptr);
}

}  // namespace

void write_estimate_csv(const std::string& path, const EstimatorResult& r) {
  const Eigen::Index n = r.q_l.cols();
  if (r.qd_l.cols() != n || r.qdd_l.cols() != n || r.p_WE.cols() != n ||
      r.p_WE_rough.cols() != n || r.q_l_rough.cols() != n) {
    throw std::invalid_argument("write_estimate_csv: " + path + ": q_l has " + std::to_string(n) +
                                " samples but qd_l " + std::to_string(r.qd_l.cols()) +
                                ", qdd_l " + std::to_string(r.qdd_l.cols()) + ", p_WE " +
                                std::to_string(r.p_WE.cols()) + ", p_WE_rough " +
                                std::to_string(r.p_WE_rough.cols()) + ", q_l_rough " +
                                std::to_string(r.q_l_rough.cols()) + "; expected equal");
  }
  const std::string tmp = path + ".tmp." + std::to_string(::getpid());
  std::FILE* f = std::fopen(tmp.c_str(), "w");
  if (f == nullptr) {
    throw std::runtime_error("write_estimate_csv: cannot create " + tmp + ": " +
                             std::strerror(errno));
  }
  std::string line = "t_s";
  for (const char* name : {"q_l_", "qd_l_", "qdd_l_"}) {
    for (int i = 1; i <= model::kJoints; ++i) line += "," + std::string(name) + std::to_string(i);
  }
  line += ",p_WE_x,p_WE_y,p_WE_z,p_WE_rough_x,p_WE_rough_y,p_WE_rough_z";
  for (int i = 1; i <= model::kJoints; ++i) line += ",q_l_rough_" + std::to_string(i);
  line += '\n';
  bool ok = std::fputs(line.c_str(), f) >= 0;
  for (Eigen::Index j = 0; ok && j < n; ++j) {
    line.clear();
    append(line, static_cast<double>(j) * r.period_s);
    for (const model::JointSeries* s : {&r.q_l, &r.qd_l, &r.qdd_l}) {
      for (int i = 0; i < model::kJoints; ++i) {
        line += ',';
        append(line, (*s)(i, j));
      }
    }
    for (const model::PointSeries* p : {&r.p_WE, &r.p_WE_rough}) {
      for (int a = 0; a < 3; ++a) {
        line += ',';
        append(line, (*p)(a, j));
      }
    }
    for (int i = 0; i < model::kJoints; ++i) {
      line += ',';
      append(line, r.q_l_rough(i, j));
    }
    line += '\n';
    ok = std::fwrite(line.data(), 1, line.size(), f) == line.size();
  }
  ok = (std::fflush(f) == 0) && ok;
  ok = (std::fclose(f) == 0) && ok;
  if (!ok) {
    std::remove(tmp.c_str());
    throw std::runtime_error("write_estimate_csv: writing " + tmp + " failed");
  }
  std::error_code ec;
  std::filesystem::rename(tmp, path, ec);
  if (ec) {
    std::remove(tmp.c_str());
    throw std::runtime_error("write_estimate_csv: cannot rename " + tmp + " to " + path + ": " +
                             ec.message());
  }
}

}  // namespace ilcan::estimation
