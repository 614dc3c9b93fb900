#include "ilcan/rt/telemetry.hpp"

#include <cmath>
#include <cstdio>

namespace ilcan::rt {

std::int64_t Distribution::quantile_ns(double q) const noexcept {
  if (count_ == 0) return 0;
  if (!(q > 0)) return min_;
  if (q >= 1) return max_;
  // Smallest rank whose cumulative count reaches q·count.
  const auto rank = static_cast<std::uint64_t>(std::ceil(q * static_cast<double>(count_)));
  std::uint64_t seen = under_;
  if (seen >= rank) return min_;
  for (std::size_t b = 0; b < kBins; ++b) {
    seen += bins_[b];
    if (seen >= rank) {
      const std::int64_t upper = origin_ + static_cast<std::int64_t>(b + 1) * bin_;
      return upper < max_ ? upper : max_;
    }
  }
  return max_;
}

CycleTelemetry::CycleTelemetry(std::int64_t nominal_period_ns) noexcept
    : period_(nominal_period_ns > 0 ? nominal_period_ns : 1),
      period_dist_(period_ - period_ / 2,
                   period_ / static_cast<std::int64_t>(Distribution::kBins) > 0
                       ? period_ / static_cast<std::int64_t>(Distribution::kBins)
                       : 1),
      exec_dist_(0, 1000),
      latency_dist_(0, 1000) {}

bool CycleTelemetry::record(const CycleTiming& c) noexcept {
  ++cycles_;
  if (c.period_ns >= 0) period_dist_.add(c.period_ns);
  exec_dist_.add(c.exec_ns);
  latency_dist_.add(c.latency_ns);
  skipped_ += c.skipped;
  const bool overrun = c.skipped > 0 || c.latency_ns + c.exec_ns > period_;
  if (overrun) {
    ++overruns_;
    ++consecutive_;
    if (consecutive_ > max_consecutive_) max_consecutive_ = consecutive_;
  } else {
    consecutive_ = 0;
  }
  return overrun;
}

void CycleTelemetry::clear() noexcept {
  cycles_ = overruns_ = consecutive_ = max_consecutive_ = skipped_ = 0;
  period_dist_.clear();
  exec_dist_.clear();
  latency_dist_.clear();
}

namespace {

std::string us(double ns) {
  char b[32];
  std::snprintf(b, sizeof b, "%10.1f", ns / 1000.0);
  return b;
}

void row(std::string& s, const char* name, const Distribution& d) {
  char b[32];
  std::snprintf(b, sizeof b, "%-8s", name);
  s += b;
  if (d.count() == 0) {
    s += "  (no samples)\n";
    return;
  }
  s += us(static_cast<double>(d.min_ns())) + us(d.mean_ns()) +
       us(static_cast<double>(d.quantile_ns(0.5))) + us(static_cast<double>(d.quantile_ns(0.99))) +
       us(static_cast<double>(d.quantile_ns(0.999))) + us(static_cast<double>(d.max_ns())) + '\n';
}

void histogram(std::string& s, const char* name, const Distribution& d) {
  if (d.count() == 0) return;
  char b[96];
  std::snprintf(b, sizeof b, "%s histogram (%.3g us bins, non-empty ones, [lo, hi) us: count):\n",
                name, static_cast<double>(d.bin_ns()) / 1000.0);
  s += b;
  std::string line = " ";
  const auto put = [&](const std::string& item) {
    if (line.size() + item.size() > 100) {
      s += line + '\n';
      line = " ";
    }
    line += ' ' + item;
  };
  const double o = static_cast<double>(d.origin_ns()) / 1000.0;
  const double w = static_cast<double>(d.bin_ns()) / 1000.0;
  if (d.underflow() > 0) {
    std::snprintf(b, sizeof b, "<%g: %llu", o, static_cast<unsigned long long>(d.underflow()));
    put(b);
  }
  for (std::size_t i = 0; i < Distribution::kBins; ++i) {
    if (d.bin(i) == 0) continue;
    std::snprintf(b, sizeof b, "[%g, %g): %llu", o + w * static_cast<double>(i),
                  o + w * static_cast<double>(i + 1), static_cast<unsigned long long>(d.bin(i)));
    put(b);
  }
  if (d.overflow() > 0) {
    std::snprintf(b, sizeof b, ">=%g: %llu", o + w * static_cast<double>(Distribution::kBins),
                  static_cast<unsigned long long>(d.overflow()));
    put(b);
  }
  s += line + '\n';
}

}  // namespace

std::string format_report(const CycleTelemetry& t, bool with_histograms) {
  std::string s;
  char b[200];
  std::snprintf(b, sizeof b,
                "cycles: %llu at %.1f us; overruns: %llu (max %llu consecutive); skipped grid "
                "points: %llu\n",
                static_cast<unsigned long long>(t.cycles()),
                static_cast<double>(t.nominal_period_ns()) / 1000.0,
                static_cast<unsigned long long>(t.overruns()),
                static_cast<unsigned long long>(t.max_consecutive_overruns()),
                static_cast<unsigned long long>(t.skipped()));
  s += b;
  std::snprintf(b, sizeof b, "%-8s%10s%10s%10s%10s%10s%10s\n", "[us]", "min", "mean", "p50", "p99",
                "p99.9", "max");
  s += b;
  row(s, "period", t.period());
  row(s, "exec", t.exec());
  row(s, "latency", t.latency());
  if (with_histograms) {
    histogram(s, "period", t.period());
    histogram(s, "exec", t.exec());
    histogram(s, "latency", t.latency());
  }
  return s;
}

}  // namespace ilcan::rt
