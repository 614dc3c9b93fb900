// Plays a tables object at the control period (Real-time controller issue): per sample j the
// motor-side reference q̄_md(j) and the feedforward torque τ_ff(j) of every joint. The player
// only views storage prepared at configure time (tables.hpp fills it); it owns nothing and
// allocates nothing.
#pragma once

#include <cstddef>
#include <cstdint>
#include <span>

namespace ilcan::control {

//! A read-only view of the two columns the real-time side plays. Sample-major: the values of
//! sample j are elements [j·joints, (j+1)·joints) of each span, so one sample is one span.
struct TablesView {
  std::size_t joints = 0;                  //!< joint count n
  std::size_t samples = 0;                 //!< sample count M
  double period_s = 0;                     //!< sample period T [s]
  std::span<const double> reference_rad;   //!< q̄_md, motor-side reference [rad], M·n values
  std::span<const double> feedforward_Nm;  //!< τ_ff, motor-side feedforward torque [Nm], M·n

  //! At least one joint and one sample, and both spans hold exactly M·n values.
  [[nodiscard]] bool valid() const noexcept {
    return joints > 0 && samples > 0 && reference_rad.size() / joints == samples &&
           reference_rad.size() % joints == 0 && feedforward_Nm.size() == reference_rad.size();
  }
  //! q̄_md(j) of every joint [rad]; j < samples, view valid().
  [[nodiscard]] std::span<const double> reference(std::size_t j) const noexcept {
    return reference_rad.subspan(j * joints, joints);
  }
  //! τ_ff(j) of every joint [Nm]; j < samples, view valid().
  [[nodiscard]] std::span<const double> feedforward(std::size_t j) const noexcept {
    return feedforward_Nm.subspan(j * joints, joints);
  }
};

//! Where the player is.
enum class PlayerStatus : std::uint8_t {
  kHolding = 0,  //!< not started: holds sample 0
  kPlaying,      //!< started: one sample per cycle
  kFinished,     //!< the final sample was played: holds it
  kInvalid,      //!< no (or an inconsistent) view: empty spans
};

//! What to apply this cycle.
struct TableSample {
  std::size_t index = 0;                         //!< sample index j
  std::span<const double> reference_rad;         //!< q̄_md(j) of every joint [rad]
  std::span<const double> feedforward_Nm;        //!< τ_ff(j) of every joint [Nm]
  PlayerStatus status = PlayerStatus::kInvalid;  //!< state when this sample was played
};

//! Holds sample 0 until start(), then advances one sample per step(), then holds the final
//! sample. Call step() once per control cycle; it returns the sample to apply in that cycle.
//! After start() the first step() plays sample 0, the next sample 1, …, the M-th plays the
//! final sample M−1 (done() turns true) and every later one plays M−1 again.
//! The viewed storage must outlive the player and stay unchanged while it plays.
class TablePlayer {
 public:
  TablePlayer() noexcept = default;  //!< an invalid player: status kInvalid, empty samples
  //! An inconsistent view (see TablesView::valid) makes an invalid player.
  explicit TablePlayer(const TablesView& view) noexcept : view_(view), valid_(view.valid()) {}

  //! Begins playing at the next step(). Idempotent while playing or finished.
  void start() noexcept { started_ = true; }
  //! Back to holding sample 0, not started.
  void rewind() noexcept {
    started_ = false;
    done_ = false;
    next_ = 0;
    index_ = 0;
  }

  //! One control cycle: the sample to apply now, then advance.
  [[nodiscard]] TableSample step() noexcept {
    if (!valid_) return TableSample{};
    index_ = next_;
    PlayerStatus s = PlayerStatus::kHolding;
    if (started_) {
      if (index_ + 1 < view_.samples) {
        next_ = index_ + 1;
        s = PlayerStatus::kPlaying;
      } else {
        done_ = true;
        s = PlayerStatus::kFinished;
      }
    }
    return TableSample{index_, view_.reference(index_), view_.feedforward(index_), s};
  }

  [[nodiscard]] std::size_t index() const noexcept { return index_; }  //!< of the last step()
  [[nodiscard]] bool started() const noexcept { return started_; }
  [[nodiscard]] bool done() const noexcept { return done_; }  //!< the final sample was played
  [[nodiscard]] bool valid() const noexcept { return valid_; }
  [[nodiscard]] std::size_t samples() const noexcept { return valid_ ? view_.samples : 0; }
  [[nodiscard]] const TablesView& view() const noexcept { return view_; }
  //! Time of the last played sample on the table's grid, index · T [s].
  [[nodiscard]] double time_s() const noexcept {
    return static_cast<double>(index_) * view_.period_s;
  }

 private:
  TablesView view_{};
  bool valid_ = false;     //!< view_.valid()
  bool started_ = false;   //!< start() was called
  bool done_ = false;      //!< the final sample was played after start()
  std::size_t next_ = 0;   //!< sample the next step() plays
  std::size_t index_ = 0;  //!< sample the last step() played
};

}  // namespace ilcan::control
