// Heartbeat consumer (heartbeat.hpp).
#include "ilcan/drivers/heartbeat.hpp"

#include <stdexcept>

#include "canopen_text.hpp"

namespace ilcan::drivers::canopen {

std::size_t HeartbeatConsumer::add(std::size_t iface, std::uint8_t node, std::int64_t timeout_ns) {
  const std::string where = "HeartbeatConsumer::add(node " + std::to_string(node) + "): ";
  if (!valid_node_id(node)) throw std::invalid_argument(where + "node id must be 1..127");
  if (timeout_ns <= 0)
    throw std::invalid_argument(where + "timeout must be > 0 ns, found " +
                                std::to_string(timeout_ns));
  if (find(iface, node) != nullptr)
    throw std::invalid_argument(where + "already watched on interface " + std::to_string(iface));
  HeartbeatNode n;
  n.iface = iface;
  n.node = node;
  n.timeout_ns = timeout_ns;
  nodes_.push_back(n);
  return nodes_.size() - 1;
}

void HeartbeatConsumer::arm(std::int64_t now_ns) noexcept {
  for (HeartbeatNode& n : nodes_) n.armed_ns = now_ns;
}

bool HeartbeatConsumer::on_frame(const RxFrame& rx) noexcept {
  if (rx.tx_echo) return false;
  std::uint8_t node = 0;
  NmtState state = NmtState::kUnknown;
  if (!decode_heartbeat(rx.frame, node, state)) return false;
  for (HeartbeatNode& n : nodes_) {
    if (n.iface != rx.iface || n.node != node) continue;
    n.heard = true;
    n.heard_state = state;
    ++n.beats;
    if (state == NmtState::kBootUp && n.heard_boot_ups < 255) ++n.heard_boot_ups;
    return true;
  }
  return false;
}

HeartbeatEvents HeartbeatConsumer::poll(std::int64_t now_ns) noexcept {
  HeartbeatEvents ev;
  const auto bump = [](std::uint8_t& c, unsigned by = 1) {
    c = static_cast<std::uint8_t>(c + by > 255 ? 255 : c + by);
  };
  for (HeartbeatNode& n : nodes_) {
    if (n.heard) {
      if (n.lost) {
        n.lost = false;
        bump(ev.recovered);
      }
      if (n.heard_state != n.state) bump(ev.state_changes);
      n.state = n.heard_state;
      n.last_ns = now_ns;
      n.boot_ups += n.heard_boot_ups;
      bump(ev.boot_ups, n.heard_boot_ups);
      n.heard = false;
      n.heard_boot_ups = 0;
    }
    const std::int64_t since = n.last_ns != kHeartbeatNever ? n.last_ns : n.armed_ns;
    if (since == kHeartbeatNever) continue;
    n.silent_ns = now_ns - since;
    if (!n.lost && n.silent_ns > n.timeout_ns) {
      n.lost = true;
      ++n.losses;
      bump(ev.lost);
    }
  }
  return ev;
}

const HeartbeatNode* HeartbeatConsumer::find(std::size_t iface, std::uint8_t node) const noexcept {
  for (const HeartbeatNode& n : nodes_)
    if (n.iface == iface && n.node == node) return &n;
  return nullptr;
}

std::size_t HeartbeatConsumer::lost_count() const noexcept {
  std::size_t k = 0;
  for (const HeartbeatNode& n : nodes_) k += n.lost ? 1U : 0U;
  return k;
}

bool HeartbeatConsumer::all_alive() const noexcept {
  for (const HeartbeatNode& n : nodes_)
    if (n.lost || n.last_ns == kHeartbeatNever) return false;
  return true;
}

std::string HeartbeatConsumer::describe(std::size_t i, const CanBus* bus) const {
  if (i >= nodes_.size()) return "heartbeat: no watched node #" + std::to_string(i);
  const HeartbeatNode& n = nodes_[i];
  std::string s =
      bus != nullptr ? detail::node_name(*bus, n.iface, n.node) : "node " + std::to_string(n.node);
  s += ": heartbeat ";
  const std::string timeout = "timeout " + detail::ms(n.timeout_ns);
  if (n.lost) {
    s += "lost: silent for " + detail::ms(n.silent_ns) + " (" + timeout + ")";
    s += n.last_ns == kHeartbeatNever ? ", never heard"
                                      : ", last state " + std::string(to_string(n.state));
  } else if (n.last_ns == kHeartbeatNever) {
    s += "not heard yet (" + timeout + ")";
  } else {
    s += "alive, state " + std::string(to_string(n.state)) + ", last heard " +
         detail::ms(n.silent_ns) + " ago (" + timeout + ")";
  }
  if (n.boot_ups != 0) s += ", " + std::to_string(n.boot_ups) + " boot-up(s)";
  return s;
}

}  // namespace ilcan::drivers::canopen
