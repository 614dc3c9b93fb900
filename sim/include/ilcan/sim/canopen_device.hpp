// The CANopen side of an emulated device (CiA 301), shared by the drive and the IMU node:
// object dictionary with the communication objects, SDO server, NMT slave, heartbeat producer
// and consumer, EMCY producer, PDO configuration and the synchronous PDO exchange.
//
// NMT: power-on and reset node restore every default and reset the application, reset
// communication restores 0x1000..0x1FFF only; both send the boot-up message (0x700+n: 00) and
// enter pre-operational. SDO in pre-operational and operational (ignored in stopped), EMCY in
// pre-operational and operational, PDOs in operational only, heartbeats in every state.
//
// SYNC in operational, in this order:
//   1. app.before_tpdo(): the application samples its actual values into the dictionary (and
//      may skip this SYNC's TPDOs);
//   2. every valid TPDO of type 1..240 whose n-th SYNC this is (type 0: when its data changed)
//      is sent — so a TPDO carries the state at the SYNC;
//   3. the latest RPDO of each synchronous RPDO (type 0..240) received since the last SYNC is
//      written to the dictionary (app.check_write / app.written per mapped object);
//   4. app.after_sync().
// A command sent in an RPDO before SYNC k therefore shows in the TPDO after SYNC k+1 (one cycle
// latency, as real drives). RPDOs of type 254/255 are applied on reception. A too short RPDO is
// dropped and a too long one used by its first bytes; each raises EMCY 0x8210 / 0x8220 once,
// until a PDO of the right length arrives.
//
// EMCY (CiA 301 §7.2.7): the device keeps the set of active errors (at most kMaxActiveErrors).
// raise_error(code) adds an error that is not active yet, sets 0x1001 to the union of the
// active errors' register bits (emcy::register_for) and sends EMCY code with that register: the
// register byte of every EMCY equals 0x1001 as read right after it. Raising an active error
// again sends nothing (one EMCY per error event). clear_error(code) removes an active error,
// recomputes 0x1001 and sends the error-reset EMCY 0x0000 with it (the remaining errors' bits).
// An error raised outside pre-operational/operational is recorded (0x1001) without an EMCY.
// Power-on and reset node clear every error; reset communication keeps them (the
// application's errors did not go away) and restores 0x1001 from them. A too short/long RPDO raises 0x8210/0x8220; a PDO of the right length
// clears it.
//
// PDO COB-ID (0x14xx/0x18xx sub 1): bits 0..29 of a valid PDO do not change (CiA 301
// §7.5.2.35): a write that changes the CAN-ID of a valid PDO aborts 0x06090030, also when it
// sets bit 31 in the same write — the master first writes the same id with bit 31 set.
//
// Heartbeat consumer (0x1016:01..n, U32 = node << 16 | time [ms], all 0 = off by default,
// CiA 301 §7.2.8.3.2.2): an entry with a non-zero time monitors that node's heartbeat
// (0x700 + node, any state byte). Monitoring starts with the first heartbeat received after the
// entry was configured (power-on, reset, or an SDO write that changed the entry); from then
// each heartbeat re-arms it. No heartbeat for more than the time → app.heartbeat_lost(node)
// once; the entry then waits for the next heartbeat and starts over (one report per loss).
// Heartbeat consumption runs in every NMT state. Entry writes abort with 0x06090030 when bits
// 24..31 are set, with 0x06040043 (general parameter incompatibility) for a non-zero time with
// node 0 or > 127, or with a node another entry already monitors with a non-zero time (CiA
// 301); time 0 switches an entry off (any node).
//
// RPDO deadline (0x1400..0x1403 sub 5 "event timer" [ms], U16 rw, default 0 = off; CiA 301:
// for an RPDO the event timer is a deadline): monitoring starts with the first RPDO of that PDO
// received in operational (a too short one does not count: it is not processed); each such RPDO
// re-arms it. No RPDO for more than the time → app.rpdo_timeout(n) once (the application sends
// the EMCY 0x8250 with its reaction); monitoring resumes with the next RPDO. Leaving
// operational, a boot, and any write to that PDO's communication or mapping objects stop it
// until the next RPDO. The PDO's 0x14xx:00 reads 5 (subs 3 and 4 do not exist: 0x06090011).
//
// Time: step(now_ns) handles everything at now_ns (receive timestamps are ignored, so any
// CanBus and any clock work): first app.advance(now), then the frames waiting, then the timers
// (SDO timeout, heartbeats, heartbeat consumers, RPDO deadlines, event timers).
// next_wakeup_ns() tells a virtual-time loop when the next timer is due. Nothing here sleeps or
// reads a clock.
//
// One SYNC per step: a step handles the frames waiting up to and including the first SYNC and
// the frames after it up to the next SYNC; that SYNC and what follows stay in the device's
// receive batch (fixed size, rx_buffered()) for the next step. So when a backlog of SYNCs
// waits (a process that stalled), the physics behind the device can advance one period per
// SYNC between steps, and every TPDO carries the state of its own SYNC, every applied RPDO its
// own torque — as on a real node, which answers each SYNC as it comes. set_sync_limit() also
// holds a device back from SYNCs beyond a count (several devices kept on the same SYNC). While
// frames wait in the batch, heartbeat consumers are not judged (the heartbeat may be among
// them), nor are RPDO deadlines (the RPDO may be). A loop that stepped the device at most once
// per SYNC anyway (the in-process lockstep) sees no difference.
//
// Configure time (constructor, od().add, finish_configuration) allocates and throws
// std::invalid_argument with what was expected and found; step() and the rest are noexcept and
// allocation-free.
#pragma once

#include <array>
#include <cstddef>
#include <cstdint>
#include <limits>
#include <span>
#include <string>

#include "ilcan/drivers/can_bus.hpp"
#include "ilcan/drivers/can_frame.hpp"
#include "ilcan/drivers/canopen.hpp"
#include "ilcan/sim/object_dictionary.hpp"
#include "ilcan/sim/pdo.hpp"
#include "ilcan/sim/sdo_server.hpp"

namespace ilcan::sim {

using drivers::canopen::NmtState;

//! A time that never comes [ns].
inline constexpr std::int64_t kNever = std::numeric_limits<std::int64_t>::max();

//! 0x1018 identity object.
struct Identity {
  std::uint32_t vendor_id = 0;     //!< sub 1
  std::uint32_t product_code = 0;  //!< sub 2
  std::uint32_t revision = 0;      //!< sub 3
  std::uint32_t serial = 0;        //!< sub 4
};

//! Communication defaults of one device.
struct DeviceConfig {
  std::uint8_t node_id = 1;                      //!< CANopen node id, 1..127
  std::size_t iface = 0;                         //!< interface of the CanBus the node uses
  std::uint32_t device_type = 0;                 //!< 0x1000
  std::string device_name = "ilcan sim device";  //!< 0x1008 (read by segmented upload)
  std::string software_version = "0.1.0";        //!< 0x100A
  Identity identity{};                           //!< 0x1018
  std::uint16_t heartbeat_ms = 0;                //!< 0x1017 default [ms], 0 = no heartbeat
  std::size_t consumer_heartbeats = 1;           //!< entries of 0x1016, 1..8
  std::int64_t sdo_timeout_ns = 1'000'000'000;   //!< stalled segmented transfer timeout [ns]
  std::array<PdoDefault, kPdoCount> rpdo{};      //!< RPDO1..4 defaults
  std::array<PdoDefault, kPdoCount> tpdo{};      //!< TPDO1..4 defaults
  //! Vendor quirk: most entries a PDO mapping takes (1..8); a larger count (0x16xx/0x1Axx sub
  //! 0) aborts 0x06040042, as drives with small PDO buffers do.
  std::size_t max_mapped_objects = kMaxMapEntries;
};

//! Fault injection on the communication side, for tests of the master. Changed at any time.
struct CommFaults {
  bool mute = false;              //!< transmit nothing at all (still listens and reacts)
  bool sdo_silent = false;        //!< never answer an SDO request
  bool heartbeat_silent = false;  //!< send no heartbeats (the boot-up message still goes out)
  //! Leaves this many SDO requests unanswered, then answers again (a lost frame; the master's
  //! retry is what gets the transfer through). Counts down.
  int sdo_drop = 0;
  //! Answers this many SDO requests sdo_late_ns late (one at a time: a request that comes while
  //! an answer is held back is answered at once), then on time again. Counts down.
  int sdo_late = 0;
  std::int64_t sdo_late_ns = 0;  //!< [ns]
  //! TPDOn goes out with this many bytes (0..8, zero-filled or cut) instead of the mapped
  //! length; -1 = as mapped.
  std::array<int, kPdoCount> tpdo_length{-1, -1, -1, -1};
};

//! Counters of one device; monotonically increasing.
struct DeviceStats {
  std::uint64_t rx_frames = 0;           //!< frames taken from the bus
  std::uint64_t ignored_frames = 0;      //!< not for this node, malformed, or not now
  std::uint64_t tx_frames = 0;           //!< frames the bus accepted
  std::uint64_t tx_failed = 0;           //!< frames the bus refused (queue full, down, ...)
  std::uint64_t syncs = 0;               //!< SYNC frames seen (every NMT state)
  std::uint64_t nmt_commands = 0;        //!< NMT commands addressed to this node
  std::uint64_t boots = 0;               //!< power-ons and resets
  std::uint64_t rpdos_received = 0;      //!< RPDO frames received in operational
  std::uint64_t rpdos_applied = 0;       //!< RPDO payloads written to the dictionary
  std::uint64_t rpdo_length_errors = 0;  //!< RPDOs with a length other than mapped
  std::uint64_t tpdos_sent = 0;          //!< TPDO frames sent
  std::uint64_t heartbeats_sent = 0;     //!< heartbeat frames sent (boot-up not included)
  std::uint64_t heartbeats_lost = 0;     //!< consumer heartbeat timeouts
  std::uint64_t rpdo_timeouts = 0;       //!< RPDO deadline (0x14xx:05) expiries
  std::uint64_t emcy_sent = 0;           //!< EMCY frames sent
};

//! What a device application (drive, IMU) provides to the CANopen side. All noexcept.
class DeviceApplication {
 public:
  virtual ~DeviceApplication() = default;
  //! Power-on or NMT reset node: the dictionary holds its defaults again; reset the rest.
  virtual void reset_application(std::int64_t now_ns) noexcept = 0;
  //! After the boot-up message went out (every boot, reset communication included).
  virtual void booted(std::int64_t /*now_ns*/) noexcept {}
  //! Moves the application (physics, timers) to now_ns; first thing in every step.
  virtual void advance(std::int64_t now_ns) noexcept = 0;
  //! 0 to accept value for application object id (index >= 0x2000), else an SDO abort code.
  //! Length and limits are already checked. Also asked for RPDO data (refused data is dropped).
  virtual std::uint32_t check_write(ObjectId /*id*/,
                                    std::span<const std::uint8_t> /*value*/) noexcept {
    return 0;
  }
  //! After an SDO download or an RPDO stored a value in application object id.
  virtual void written(ObjectId /*id*/, std::int64_t /*now_ns*/) noexcept {}
  //! At SYNC in operational, before the TPDOs are sampled. Return false to send no TPDO at
  //! this SYNC (a sample the device skips).
  [[nodiscard]] virtual bool before_tpdo(std::int64_t /*now_ns*/) noexcept { return true; }
  //! At SYNC in operational, after the synchronous RPDOs were applied.
  virtual void after_sync(std::int64_t /*now_ns*/) noexcept {}
  //! A monitored node's heartbeat did not come within its 0x1016 time (reported once).
  virtual void heartbeat_lost(std::uint8_t /*node*/, std::int64_t /*now_ns*/) noexcept {}
  //! The heartbeat of a node reported lost came again (monitoring resumed).
  virtual void heartbeat_resumed(std::uint8_t /*node*/, std::int64_t /*now_ns*/) noexcept {}
  //! RPDO n (1..4) did not come within its deadline 0x1400+n-1:05 (reported once per expiry;
  //! in operational only). The device sends no EMCY itself: the application does (0x8250).
  virtual void rpdo_timeout(int /*n*/, std::int64_t /*now_ns*/) noexcept {}
  //! RPDO n came again after rpdo_timeout(n).
  virtual void rpdo_resumed(int /*n*/, std::int64_t /*now_ns*/) noexcept {}
  //! The NMT state changed (also on boot, to pre-operational: a boot passes through kBootUp
  //! without a call, after reset_application() for a reset node or power-on).
  virtual void nmt_changed(NmtState /*state*/, std::int64_t /*now_ns*/) noexcept {}
  //! Earliest time the application wants a step [ns]; kNever for none.
  [[nodiscard]] virtual std::int64_t app_wakeup_ns() const noexcept { return kNever; }
};

//! One CANopen slave on one interface of a CanBus.
class CanopenDevice final : private SdoWriter {
 public:
  //! Adds the communication objects (0x1000..0x1FFF) to the dictionary; the application adds
  //! its own with od().add() and then calls finish_configuration(). bus and app must outlive
  //! the device. @throws std::invalid_argument for a node id outside 1..127, an iface the bus
  //! does not have, 0x1016 entries outside 1..8, a non-positive SDO timeout.
  CanopenDevice(drivers::CanBus& bus, DeviceConfig config, DeviceApplication& app);

  //! Checks the default PDOs against the finished dictionary.
  //! @throws std::invalid_argument naming the PDO, the entry and the abort reason.
  void finish_configuration();

  //! The dictionary (add manufacturer objects at configure time; read and set at any time).
  [[nodiscard]] ObjectDictionary& od() noexcept { return od_; }
  [[nodiscard]] const ObjectDictionary& od() const noexcept { return od_; }

  //! Runs the node up to now_ns: boots on the first step after power-on, advances the
  //! application, handles the frames waiting, runs the timers. now_ns never goes back (an
  //! earlier time is taken as the last one).
  void step(std::int64_t now_ns) noexcept;
  //! When the next timer is due [ns] (kNever if none); the last step time before booting.
  //! Frames held in the receive batch are not a timer: see rx_buffered().
  [[nodiscard]] std::int64_t next_wakeup_ns() const noexcept;
  //! Received frames wait in the device's batch for the next step (a SYNC beyond this step's
  //! one, or beyond the sync limit, and what came after it).
  [[nodiscard]] bool rx_buffered() const noexcept { return rx_next_ < rx_count_; }
  //! A step handles a SYNC only while stats().syncs < limit (default: no limit); a SYNC beyond
  //! it waits in the receive batch, with every frame behind it.
  void set_sync_limit(std::uint64_t limit) noexcept { sync_limit_ = limit; }

  //! Most errors active at once (a further one is sent but not recorded).
  static constexpr std::size_t kMaxActiveErrors = 8;
  //! Raises error code (not 0): EMCY code with the new 0x1001, when the error was not active.
  //! Returns true when an EMCY went out.
  bool raise_error(std::uint16_t code) noexcept;
  //! Clears error code: error-reset EMCY 0x0000 with the new 0x1001, when it was active.
  //! Returns true when an EMCY went out.
  bool clear_error(std::uint16_t code) noexcept;
  //! True while code is active.
  [[nodiscard]] bool error_active(std::uint16_t code) const noexcept;
  //! 0x1001 (the union of the active errors' bits).
  [[nodiscard]] std::uint8_t error_register() const noexcept;
  //! Sends TPDO n (1..4) now if it is valid, event-driven (type 254/255) and the node is
  //! operational; false otherwise.
  bool request_tpdo(int n) noexcept;

  //! Powers the node off (silent, deaf, kUnknown) or on (boots at the next step).
  void set_power(bool on) noexcept;
  [[nodiscard]] bool powered() const noexcept { return powered_; }
  //! NMT state; kUnknown while powered off or not booted yet.
  [[nodiscard]] NmtState nmt_state() const noexcept { return nmt_; }
  [[nodiscard]] std::uint8_t node_id() const noexcept { return config_.node_id; }
  //! Producer heartbeat time 0x1017 [ms].
  [[nodiscard]] std::uint16_t heartbeat_ms() const noexcept { return heartbeat_ms_; }
  //! Time of the last step [ns].
  [[nodiscard]] std::int64_t now_ns() const noexcept { return now_; }

  [[nodiscard]] CommFaults& faults() noexcept { return faults_; }
  [[nodiscard]] const DeviceStats& stats() const noexcept { return stats_; }
  [[nodiscard]] const SdoServerStats& sdo_stats() const noexcept { return sdo_.stats(); }

 private:
  //! Runtime view of one PDO, rebuilt from the dictionary whenever its objects change.
  struct Pdo {
    PdoDirection dir = PdoDirection::kReceive;
    int n = 1;                                         //!< PDO number 1..4
    ObjectId cob_obj = kNoObject;                      //!< 0x14xx/0x18xx sub 1
    ObjectId type_obj = kNoObject;                     //!< sub 2
    ObjectId event_obj = kNoObject;                    //!< sub 5: TPDO event timer, RPDO deadline
    ObjectId count_obj = kNoObject;                    //!< 0x16xx/0x1Axx sub 0
    std::array<ObjectId, kMaxMapEntries> entry_obj{};  //!< subs 1..8
    bool valid = false;                                //!< COB-ID bit 31 clear
    bool usable = false;                               //!< valid, mapped, resolvable
    std::uint32_t can_id = 0;                          //!< 11-bit CAN-ID
    std::uint8_t type = 1;                             //!< transmission type
    std::uint8_t count = 0;                            //!< mapped entries
    std::uint8_t length = 0;                           //!< mapped length [bytes]
    std::array<ObjectId, kMaxMapEntries> ids{};        //!< mapped objects (kNoObject: dummy)
    std::array<std::uint8_t, kMaxMapEntries> sizes{};  //!< their sizes [bytes]
    std::array<std::uint8_t, 8> data{};                //!< RPDO: pending payload; TPDO: last sent
    bool pending = false;                              //!< RPDO: data waits for the next SYNC
    bool length_error = false;                         //!< RPDO: EMCY for a bad length already sent
    bool sent_once = false;                            //!< TPDO type 0: data holds the last sent
    std::uint8_t sync_count = 0;                       //!< TPDO: SYNCs since the last transmission
    std::int64_t next_event_ns = kNever;  //!< TPDO 254/255: next event timer expiry [ns]
    std::uint16_t deadline_ms = 0;        //!< RPDO: sub 5 [ms], 0 = not monitored
    std::int64_t deadline_ns = kNever;    //!< RPDO: timeout when no RPDO by then [ns]; kNever: off
    bool timed_out = false;               //!< RPDO: rpdo_timeout() reported, no RPDO since
  };
  //! One 0x1016 entry.
  struct Consumer {
    std::uint8_t node = 0;         //!< monitored node (0: entry unused)
    std::uint16_t ms = 0;          //!< consumer time [ms]
    bool active = false;           //!< a heartbeat was heard since (re)configuration
    bool lost = false;             //!< heartbeat_lost() reported, no heartbeat since
    std::int64_t deadline_ns = 0;  //!< lost when no heartbeat by then [ns]
  };
  enum class BootKind : std::uint8_t { kPowerOn, kResetNode, kResetCommunication };

  std::uint32_t sdo_write(ObjectId id, std::span<const std::uint8_t> value) noexcept override;
  std::uint32_t check_comm_write(ObjectId id, std::span<const std::uint8_t> value) const noexcept;
  void comm_written(ObjectId id) noexcept;
  Pdo* pdo_of_object(std::uint16_t index) noexcept;
  const Pdo* pdo_of_object(std::uint16_t index) const noexcept;

  void boot(BootKind kind) noexcept;
  void set_nmt(NmtState s) noexcept;
  void handle(const drivers::CanFrame& f) noexcept;
  void on_nmt(const drivers::CanFrame& f) noexcept;
  void on_sync() noexcept;
  void on_sdo(const drivers::CanFrame& f) noexcept;
  void on_heartbeat(std::uint8_t node) noexcept;
  void on_rpdo(Pdo& p, const drivers::CanFrame& f) noexcept;
  void apply_rpdo(Pdo& p, const std::uint8_t* data) noexcept;
  void send_tpdo(Pdo& p) noexcept;
  std::size_t pack_tpdo(const Pdo& p, std::array<std::uint8_t, 8>& out) const noexcept;
  void run_timers() noexcept;
  void rebuild_pdo(Pdo& p) noexcept;
  void rebuild_consumers() noexcept;
  void reset_tpdo_timers() noexcept;
  void drain() noexcept;
  bool send(std::uint32_t id, const std::uint8_t* data, std::size_t len) noexcept;
  bool send_emcy(std::uint16_t code) noexcept;
  void update_error_register() noexcept;

  drivers::CanBus* bus_;
  DeviceConfig config_;
  DeviceApplication* app_;
  ObjectDictionary od_;
  SdoServer sdo_;
  CommFaults faults_{};
  DeviceStats stats_{};

  bool powered_ = true;
  bool booted_ = false;
  NmtState nmt_ = NmtState::kUnknown;
  std::int64_t now_ = 0;                     //!< last step time [ns]
  std::int64_t heartbeat_next_ns_ = kNever;  //!< next heartbeat due [ns]
  //! 0x1017 [ms], read from the dictionary where it changes (boot, SDO write): every step
  //! needs it, a dictionary read decodes bytes.
  std::uint16_t heartbeat_ms_ = 0;

  ObjectId error_register_obj_ = kNoObject;
  std::array<std::uint16_t, kMaxActiveErrors> errors_{};  //!< active error codes
  std::size_t error_count_ = 0;                           //!< of them in use
  ObjectId heartbeat_obj_ = kNoObject;
  std::array<ObjectId, 8> consumer_obj_{};
  std::array<Consumer, 8> consumers_{};
  std::array<Pdo, kPdoCount> rpdo_{};
  std::array<Pdo, kPdoCount> tpdo_{};
  SdoPayload late_sdo_{};                  //!< an SDO answer held back (CommFaults::sdo_late)
  std::int64_t late_sdo_ns_ = kNever;      //!< when it goes out [ns]; kNever: none held
  std::array<drivers::RxFrame, 16> rx_{};  //!< receive batch
  std::size_t rx_next_ = 0;                //!< first frame of rx_ not handled yet
  std::size_t rx_count_ = 0;               //!< frames in rx_
  std::uint64_t sync_limit_ = std::numeric_limits<std::uint64_t>::max();  //!< see set_sync_limit
};

}  // namespace ilcan::sim
