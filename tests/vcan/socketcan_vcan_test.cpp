// SocketCanBus against a real Linux kernel on vcan (run by scripts/vcan-vm.sh: natively where
// the kernel has SocketCAN, otherwise inside a QEMU VM with Debian's kernel). Real can-utils
// (candump, cansend, cangen, canplayer) talk to our bus; nothing is mocked.
#include <gtest/gtest.h>
#include <signal.h>
#include <spawn.h>
#include <sys/ptrace.h>
#include <sys/syscall.h>
#include <sys/user.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cerrno>
#include <cstddef>
#include <map>
#include <span>

#include <chrono>
#include <cstdlib>
#include <ctime>
#include <filesystem>
#include <fstream>
#include <initializer_list>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include "ilcan/drivers/can_link.hpp"
#include "ilcan/drivers/candump_log.hpp"
#include "ilcan/drivers/error_frame.hpp"
#include "ilcan/drivers/socketcan_bus.hpp"
#include "shell.hpp"

using namespace ilcan::drivers;
namespace fs = std::filesystem;
using ilcan::test::spawn_shell;
using ilcan::test::wait_exit;

namespace {

std::string env_or(const char* name, const char* fallback) {
  const char* v = std::getenv(name);
  return v != nullptr && *v != '\0' ? v : fallback;
}
const std::string kVcan0 = env_or("ILCAN_VCAN0", "vcan0");
const std::string kVcan1 = env_or("ILCAN_VCAN1", "vcan1");
const std::string kVcanFd = env_or("ILCAN_VCANFD0", "vcanfd0");

// Receives until `want` frames arrived or timeout; returns them.
std::vector<RxFrame> receive_n(SocketCanBus& bus, std::size_t want, int timeout_ms = 5000) {
  std::vector<RxFrame> got;
  std::vector<RxFrame> buf(64);
  const auto end = std::chrono::steady_clock::now() + std::chrono::milliseconds(timeout_ms);
  while (got.size() < want && std::chrono::steady_clock::now() < end) {
    bus.wait_readable(50);
    const std::size_t n = bus.receive(buf);
    got.insert(got.end(), buf.begin(), buf.begin() + static_cast<std::ptrdiff_t>(n));
  }
  return got;
}

CanFrame data_frame(std::uint32_t id, std::size_t len, std::uint8_t seed, bool ext = false) {
  CanFrame f;
  f.id = id;
  f.len = static_cast<std::uint8_t>(len);
  if (ext) f.flags |= kExtended;
  for (std::size_t i = 0; i < len; ++i) f.data[i] = static_cast<std::uint8_t>(seed + i * 7);
  return f;
}

std::int64_t realtime_ns() {
  timespec ts{};
  clock_gettime(CLOCK_REALTIME, &ts);
  return static_cast<std::int64_t>(ts.tv_sec) * 1'000'000'000 + ts.tv_nsec;
}

// A fresh temporary directory for can-utils' output files.
fs::path temp_dir(const std::string& name) {
  fs::path d = fs::temp_directory_path() / ("ilcan-vcan-" + name + "-" + std::to_string(getpid()));
  fs::remove_all(d);
  fs::create_directories(d);
  return d;
}

// Starts candump -l in dir; waits until it is listening (its socket exists) conservatively.
pid_t start_candump(const fs::path& dir, const std::string& args) {
  const pid_t pid = spawn_shell("cd '" + dir.string() + "' && exec candump " + args);
  std::this_thread::sleep_for(std::chrono::milliseconds(800));  // the VM is slow to exec
  return pid;
}

fs::path only_log_in(const fs::path& dir) {
  for (const auto& e : fs::directory_iterator(dir))
    if (e.path().extension() == ".log") return e.path();
  return {};
}

TEST(Vcan, KernelHasSocketCan) { ASSERT_TRUE(socketcan_available()); }

TEST(Vcan, ClassicFramesBetweenTwoSocketsWithKernelTimestamps) {
  SocketCanBus a({.interfaces = {kVcan0}});
  SocketCanBus b({.interfaces = {kVcan0}});
  EXPECT_FALSE(a.fd_capable(0));
  std::vector<CanFrame> tx;
  for (std::uint32_t i = 0; i < 100; ++i) tx.push_back(data_frame(0x100 + i % 50, i % 9, static_cast<std::uint8_t>(i)));
  tx.push_back(data_frame(0x1ABCDE0F, 8, 3, true));
  CanFrame rtr;
  rtr.id = 0x7FF;
  rtr.flags = kRemote;
  rtr.len = 4;
  tx.push_back(rtr);
  const std::int64_t before = realtime_ns();
  const SendResult r = a.send(0, tx);
  ASSERT_EQ(r.sent, tx.size()) << to_string(r.status);
  const auto rx = receive_n(b, tx.size());
  const std::int64_t after = realtime_ns();
  ASSERT_EQ(rx.size(), tx.size());
  for (std::size_t i = 0; i < tx.size(); ++i) {
    EXPECT_EQ(rx[i].frame, tx[i]) << "frame " << i;
    EXPECT_EQ(rx[i].iface, 0);
    EXPECT_FALSE(rx[i].tx_echo);
    // Kernel receive timestamps (CLOCK_REALTIME) lie between send and receive, in order.
    EXPECT_GE(rx[i].t_ns, before - 1'000'000);
    EXPECT_LE(rx[i].t_ns, after);
    if (i > 0) {
      EXPECT_GE(rx[i].t_ns, rx[i - 1].t_ns);
    }
  }
  EXPECT_EQ(a.counters(0).tx_frames, tx.size());
  EXPECT_EQ(b.counters(0).rx_frames, tx.size());
  // The sender does not see its own frames unless asked to.
  std::vector<RxFrame> none(4);
  EXPECT_EQ(a.receive(none), 0U);
}

// The system calls a send() makes, counted by the kernel's own ptrace stops (not a mock): a
// forked child opens the bus, sends between two getppid() markers, and reports its SendResult
// through a pipe. Returns the syscall numbers seen between the markers, with their counts.
struct TracedSend {
  std::map<long, int> syscalls;  //!< syscall number -> calls between the markers
  SendResult result;             //!< what the child's send() returned
  BusCounters counters;          //!< the child's counters after it
  bool ok = false;               //!< the trace ran to the child's exit
};

#if defined(__x86_64__)
TracedSend traced_send(const std::string& iface, const std::vector<CanFrame>& frames) {
  TracedSend t;
  int fds[2];
  if (::pipe(fds) != 0) return t;
  const pid_t child = ::fork();
  if (child == 0) {
    ::close(fds[0]);
    ::ptrace(PTRACE_TRACEME, 0, nullptr, nullptr);
    ::raise(SIGSTOP);
    SocketCanBus bus({.interfaces = {iface}});
    ::syscall(SYS_getppid);  // marker: from here
    const SendResult r = bus.send(0, frames);
    ::syscall(SYS_getppid);  // marker: to here
    struct {
      SendResult r;
      BusCounters c;
    } out{r, bus.counters(0)};
    const bool wrote = ::write(fds[1], &out, sizeof out) == static_cast<ssize_t>(sizeof out);
    ::_exit(wrote ? 0 : 1);
  }
  ::close(fds[1]);
  int status = 0;
  ::waitpid(child, &status, 0);  // the SIGSTOP
  ::ptrace(PTRACE_SETOPTIONS, child, nullptr,
           reinterpret_cast<void*>(PTRACE_O_TRACESYSGOOD | PTRACE_O_EXITKILL));
  int markers = 0;
  bool entry = true;  // syscall stops alternate entry, exit
  int deliver = 0;
  for (;;) {
    ::ptrace(PTRACE_SYSCALL, child, nullptr, reinterpret_cast<void*>(static_cast<long>(deliver)));
    deliver = 0;
    if (::waitpid(child, &status, 0) != child) break;
    if (WIFEXITED(status) || WIFSIGNALED(status)) break;
    if (!WIFSTOPPED(status)) continue;
    if (WSTOPSIG(status) != (SIGTRAP | 0x80)) {
      deliver = WSTOPSIG(status);  // a signal for the child, not a syscall stop
      continue;
    }
    if (entry) {
      user_regs_struct regs{};
      ::ptrace(PTRACE_GETREGS, child, nullptr, &regs);
      const long nr = static_cast<long>(regs.orig_rax);
      if (nr == SYS_getppid) {
        ++markers;
      } else if (markers == 1) {
        ++t.syscalls[nr];
      }
    }
    entry = !entry;
  }
  struct {
    SendResult r;
    BusCounters c;
  } in{};
  const bool got = ::read(fds[0], &in, sizeof in) == static_cast<ssize_t>(sizeof in);
  ::close(fds[0]);
  t.result = in.r;
  t.counters = in.c;
  t.ok = got && markers == 2 && WIFEXITED(status) && WEXITSTATUS(status) == 0;
  return t;
}

std::string syscall_list(const std::map<long, int>& m) {
  std::string s;
  for (const auto& [nr, n] : m) s += " #" + std::to_string(nr) + " x" + std::to_string(n);
  return s.empty() ? " none" : s;
}

// One cycle's frames (here 20, the most a bus of the default robot carries in a cycle is 9) are
// one sendmmsg(2), not a write(2) per frame; 70 frames are ceil(70 / kBatch) = 3 calls.
TEST(Vcan, SendOfManyFramesIsOneSendmmsgPerBatch) {
  SocketCanBus rx({.interfaces = {kVcan0}});
  for (const std::size_t count : {std::size_t{20}, std::size_t{70}}) {
    std::vector<CanFrame> tx;
    for (std::uint32_t i = 0; i < count; ++i)
      tx.push_back(data_frame(0x200 + i, i % 9, static_cast<std::uint8_t>(i)));
    const TracedSend t = traced_send(kVcan0, tx);
    ASSERT_TRUE(t.ok) << "the traced child did not run to its end";
    EXPECT_EQ(t.result.sent, count);
    EXPECT_EQ(t.result.status, BusStatus::kOk);
    EXPECT_EQ(t.counters.tx_frames, count);
    const int batches = static_cast<int>((count + SocketCanBus::kBatch - 1) / SocketCanBus::kBatch);
    EXPECT_EQ(t.syscalls.count(SYS_sendmmsg) ? t.syscalls.at(SYS_sendmmsg) : 0, batches)
        << count << " frames; syscalls:" << syscall_list(t.syscalls);
    EXPECT_EQ(t.syscalls.size(), 1U) << "only sendmmsg; syscalls:" << syscall_list(t.syscalls);
    const auto got = receive_n(rx, count);
    ASSERT_EQ(got.size(), count);
    for (std::size_t i = 0; i < count; ++i) EXPECT_EQ(got[i].frame, tx[i]) << "frame " << i;
  }
}

// A refusal inside a batch: the kernel takes the frames before it and drops the refused one's
// errno; send() must still report that refusal's own status (EINVAL for a 12-byte classic
// frame: kInvalid, an OS error with its errno), not "would block", and send nothing after it.
TEST(Vcan, ARefusalInsideABatchReportsItsOwnStatusAndKeepsTheOrder) {
  SocketCanBus rx({.interfaces = {kVcan0}});
  std::vector<CanFrame> tx = {data_frame(0x301, 8, 1), data_frame(0x302, 2, 2),
                              data_frame(0x303, 8, 3), data_frame(0x304, 8, 4)};
  tx[2].len = 12;  // classic frames carry at most 8 bytes: the kernel refuses it (EINVAL)
  const TracedSend t = traced_send(kVcan0, tx);
  ASSERT_TRUE(t.ok) << "the traced child did not run to its end";
  EXPECT_EQ(t.result.sent, 2U);
  EXPECT_EQ(t.result.status, BusStatus::kInvalid) << to_string(t.result.status);
  EXPECT_EQ(t.counters.tx_frames, 2U);
  EXPECT_EQ(t.counters.os_errors, 1U);
  EXPECT_EQ(t.counters.last_errno, EINVAL);
  // The batch, then one call at the refused frame that fails with its reason.
  EXPECT_EQ(t.syscalls.count(SYS_sendmmsg) ? t.syscalls.at(SYS_sendmmsg) : 0, 2)
      << "syscalls:" << syscall_list(t.syscalls);
  const auto got = receive_n(rx, 3, 1000);
  ASSERT_EQ(got.size(), 2U);
  EXPECT_EQ(got[0].frame, tx[0]);
  EXPECT_EQ(got[1].frame, tx[1]);
  // An FD frame inside a batch on a classic link: the frames before it go, then kInvalid.
  SocketCanBus a({.interfaces = {kVcan0}});
  std::vector<CanFrame> mixed = {data_frame(0x311, 1, 1), data_frame(0x312, 1, 2),
                                 data_frame(0x313, 12, 3)};
  mixed[2].flags |= kFd;
  const SendResult r = a.send(0, mixed);
  EXPECT_EQ(r.sent, 2U);
  EXPECT_EQ(r.status, BusStatus::kInvalid);
  EXPECT_EQ(a.counters(0).tx_frames, 2U);
  EXPECT_EQ(receive_n(rx, 3, 1000).size(), 2U);
}
#endif

TEST(Vcan, OwnFramesEchoWhenAsked) {
  SocketCanBus a({.interfaces = {kVcan0}, .receive_own = true});
  const CanFrame f = data_frame(0x321, 3, 9);
  ASSERT_EQ(a.send(0, std::span(&f, 1)).sent, 1U);
  const auto rx = receive_n(a, 1);
  ASSERT_EQ(rx.size(), 1U);
  EXPECT_TRUE(rx[0].tx_echo);
  EXPECT_EQ(rx[0].frame, f);
}

TEST(Vcan, CanFdFramesWithFlags) {
  SocketCanBus a({.interfaces = {kVcanFd}});
  SocketCanBus b({.interfaces = {kVcanFd}});
  ASSERT_TRUE(a.fd_capable(0)) << kVcanFd << " must have mtu 72";
  std::vector<CanFrame> tx;
  for (std::uint8_t len : std::initializer_list<std::uint8_t>{0, 1, 8, 12, 16, 20, 24, 32, 48, 64}) {
    CanFrame f = data_frame(0x123U + len, len, len);
    f.flags |= kFd;
    f.fd_flags = static_cast<std::uint8_t>(len % 2 ? kBrs : kBrs | kEsi);
    tx.push_back(f);
  }
  tx.push_back(data_frame(0x55, 8, 1));  // classic frames still pass on an FD link
  ASSERT_EQ(a.send(0, tx).sent, tx.size());
  const auto rx = receive_n(b, tx.size());
  ASSERT_EQ(rx.size(), tx.size());
  for (std::size_t i = 0; i < tx.size(); ++i) {
    // Newer kernels add the FDF marker (0x4) to received FD frames; compare the rest.
    CanFrame got = rx[i].frame;
    got.fd_flags &= static_cast<std::uint8_t>(~kFdf);
    EXPECT_EQ(got, tx[i]) << "frame " << i;
  }
}

TEST(Vcan, FdFrameOnAClassicLinkIsRefusedNotSent) {
  SocketCanBus a({.interfaces = {kVcan0}});
  CanFrame f = data_frame(0x10, 12, 0);
  f.flags |= kFd;
  const SendResult r = a.send(0, std::span(&f, 1));
  EXPECT_EQ(r.sent, 0U);
  EXPECT_EQ(r.status, BusStatus::kInvalid);
  EXPECT_EQ(a.send(7, std::span(&f, 1)).status, BusStatus::kInvalid);  // no such interface
}

TEST(Vcan, FiltersLetOnlyConfiguredIdsThrough) {
  SocketCanBus a({.interfaces = {kVcan0}});
  SocketCanBus b({.interfaces = {kVcan0},
                  .filters = {{.id = 0x181, .mask = 0x7FF}, {.id = 0x200, .mask = 0x780}}});
  std::vector<CanFrame> tx = {data_frame(0x181, 8, 1), data_frame(0x182, 8, 2),
                              data_frame(0x205, 4, 3), data_frame(0x281, 8, 4),
                              data_frame(0x181, 8, 5, true)};  // 29-bit 0x181: other format
  ASSERT_EQ(a.send(0, tx).sent, tx.size());
  const auto rx = receive_n(b, 3, 1500);
  ASSERT_EQ(rx.size(), 2U);
  EXPECT_EQ(rx[0].frame, tx[0]);
  EXPECT_EQ(rx[1].frame, tx[2]);
}

TEST(Vcan, SeveralInterfacesAtOnce) {
  SocketCanBus a({.interfaces = {kVcan0, kVcan1}});
  SocketCanBus b({.interfaces = {kVcan0, kVcan1}});
  EXPECT_EQ(b.interface_name(1), kVcan1);
  const CanFrame f0 = data_frame(0x10, 1, 1);
  const CanFrame f1 = data_frame(0x11, 2, 2);
  ASSERT_EQ(a.send(0, std::span(&f0, 1)).sent, 1U);
  ASSERT_EQ(a.send(1, std::span(&f1, 1)).sent, 1U);
  auto rx = receive_n(b, 2);
  ASSERT_EQ(rx.size(), 2U);
  std::sort(rx.begin(), rx.end(), [](const RxFrame& x, const RxFrame& y) { return x.iface < y.iface; });
  EXPECT_EQ(rx[0].iface, 0);
  EXPECT_EQ(rx[0].frame, f0);
  EXPECT_EQ(rx[1].iface, 1);
  EXPECT_EQ(rx[1].frame, f1);
}

TEST(Vcan, KernelDropsAreCountedWithRxqOverflow) {
  SocketCanBus a({.interfaces = {kVcan0}});
  // A tiny receive buffer that nobody reads while we flood it.
  SocketCanBus b({.interfaces = {kVcan0}, .rcvbuf_bytes = 1024});
  std::vector<CanFrame> tx(2000, data_frame(0x42, 8, 0));
  std::size_t sent = 0;
  for (int tries = 0; sent < tx.size() && tries < 10000; ++tries) {
    sent += a.send(0, std::span(tx).subspan(sent)).sent;
  }
  ASSERT_EQ(sent, tx.size());
  const auto rx = receive_n(b, tx.size(), 1000);
  EXPECT_LT(rx.size(), tx.size());
  EXPECT_GT(rx.size(), 0U);
  // The kernel stamps its drop count on the next frame it queues: send a marker.
  const CanFrame marker = data_frame(0x43, 1, 0);
  ASSERT_EQ(a.send(0, std::span(&marker, 1)).sent, 1U);
  const auto last = receive_n(b, 1);
  ASSERT_EQ(last.size(), 1U);
  EXPECT_EQ(last[0].frame, marker);
  // Every frame is either received or counted as dropped by the kernel.
  EXPECT_EQ(rx.size() + b.counters(0).rx_dropped, tx.size())
      << "received " << rx.size() << ", dropped " << b.counters(0).rx_dropped;
}

TEST(Vcan, ErrorFramesFromCansendAreReceivedAndDecoded) {
  SocketCanBus b({.interfaces = {kVcan0}});
  SocketCanBus no_errors({.interfaces = {kVcan0}, .error_mask = 0});
  ASSERT_EQ(ilcan::test::run_shell("cansend " + kVcan0 + " 20000040#0000000000007F80"), 0);
  const auto rx = receive_n(b, 1);
  ASSERT_EQ(rx.size(), 1U);
  ASSERT_TRUE(rx[0].frame.error());
  const ErrorFrameInfo e = decode_error_frame(rx[0].frame);
  EXPECT_EQ(e.classes, kErrBusOff);
  EXPECT_EQ(e.condition, BusCondition::kBusOff);
  EXPECT_EQ(e.tx_errors, 0x7F);
  EXPECT_EQ(e.rx_errors, 0x80);
  EXPECT_EQ(b.counters(0).rx_error_frames, 1U);
  std::vector<RxFrame> buf(4);
  EXPECT_EQ(no_errors.receive(buf), 0U) << "error mask 0 must filter error frames";
}

TEST(Vcan, RealCandumpCapturesOurFramesAndOurReaderParsesIt) {
  const fs::path dir = temp_dir("candump");
  SocketCanBus a({.interfaces = {kVcan0, kVcanFd}});
  std::vector<CanFrame> classic;
  for (std::uint32_t i = 0; i < 40; ++i)
    classic.push_back(data_frame(0x180 + i % 7, i % 9, static_cast<std::uint8_t>(i * 3), i % 5 == 0));
  std::vector<CanFrame> fd;
  for (std::uint8_t len : std::initializer_list<std::uint8_t>{0, 12, 64}) {
    CanFrame f = data_frame(0x2AA, len, len);
    f.flags |= kFd;
    f.fd_flags = kBrs;
    fd.push_back(f);
  }
  const std::size_t total = classic.size() + fd.size();
  const pid_t pid = start_candump(
      dir, "-l -n " + std::to_string(total) + " -T 8000 " + kVcan0 + " " + kVcanFd);
  ASSERT_EQ(a.send(0, classic).sent, classic.size());
  ASSERT_EQ(a.send(1, fd).sent, fd.size());
  ASSERT_EQ(wait_exit(pid), 0);
  const fs::path file = only_log_in(dir);
  ASSERT_FALSE(file.empty()) << "candump -l wrote no log in " << dir;
  const CandumpLog log = read_candump_file(file.string());
  ASSERT_EQ(log.entries.size(), total);
  std::size_t ci = 0;
  std::size_t fi = 0;
  for (const LogEntry& e : log.entries) {
    const std::string& name = log.interfaces.at(e.iface);
    CanFrame got = e.frame;
    if (name == kVcan0) {
      ASSERT_LT(ci, classic.size());
      EXPECT_EQ(got, classic[ci++]);
    } else {
      ASSERT_EQ(name, kVcanFd);
      ASSERT_LT(fi, fd.size());
      got.fd_flags &= static_cast<std::uint8_t>(~kFdf);
      EXPECT_EQ(got, fd[fi++]);
    }
  }
  // Our re-emit is candump's own text, byte for byte.
  std::ostringstream text;
  text << std::ifstream(file).rdbuf();
  const std::string original = text.str();
  EXPECT_EQ(format_candump(log), original);
  fs::remove_all(dir);
}

TEST(Vcan, CangenTrafficIsReceivedByOurBus) {
  SocketCanBus b({.interfaces = {kVcan0}});
  // 40 frames with 29-bit ids and incrementing payload, then 10 remote frames, 1 ms apart.
  ASSERT_EQ(ilcan::test::run_shell("cangen " + kVcan0 + " -n 40 -g 1 -e -L 8 -D i"), 0);
  ASSERT_EQ(ilcan::test::run_shell("cangen " + kVcan0 + " -n 10 -g 1 -R"), 0);
  const auto rx = receive_n(b, 50);
  ASSERT_EQ(rx.size(), 50U);
  for (std::size_t i = 0; i < 40; ++i) {
    EXPECT_TRUE(rx[i].frame.extended()) << i;
    EXPECT_EQ(rx[i].frame.len, 8) << i;
    EXPECT_EQ(rx[i].frame.data[0], static_cast<std::uint8_t>(i)) << i;  // -D i counts up
  }
  for (std::size_t i = 40; i < 50; ++i) EXPECT_TRUE(rx[i].frame.remote()) << i;
}

TEST(Vcan, CanplayerAcceptsWhatWeWriteAndReplaysIt) {
  const fs::path dir = temp_dir("canplayer");
  const fs::path file = dir / "ours.log";
  std::vector<CanFrame> frames;
  {
    CandumpWriter w(file.string(), 0);
    for (std::uint32_t i = 0; i < 30; ++i) {
      LogEntry e;
      e.sec = 1'700'000'000;
      e.nsec = i * 1'000'000;
      e.frame = data_frame(0x300 + i, i % 9, static_cast<std::uint8_t>(i), i % 4 == 0);
      frames.push_back(e.frame);
      w.write(e, "vcan0");
    }
    w.close();
  }
  SocketCanBus b({.interfaces = {kVcan1}});
  // Replay the vcan0 log onto vcan1 (canplayer's target=source mapping), without delays.
  ASSERT_EQ(ilcan::test::run_shell("canplayer -t -I '" + file.string() + "' " + kVcan1 + "=vcan0"), 0);
  const auto rx = receive_n(b, frames.size());
  ASSERT_EQ(rx.size(), frames.size());
  for (std::size_t i = 0; i < frames.size(); ++i) EXPECT_EQ(rx[i].frame, frames[i]) << i;
  fs::remove_all(dir);
}

TEST(Vcan, LinkControlSaysVirtualAndCarriesOn) {
  auto link = make_netlink_link_control();
  const LinkInfo info = link->query(kVcan0);
  EXPECT_TRUE(info.exists);
  EXPECT_TRUE(info.is_virtual);
  EXPECT_TRUE(info.up);
  EXPECT_EQ(info.mtu, 16);
  EXPECT_EQ(info.state, LinkState::kNotApplicable);
  const LinkResult r = link->configure(kVcan0, {.bitrate = 1'000'000, .restart_ms = 100});
  EXPECT_TRUE(r.ok) << r.message;
  EXPECT_FALSE(r.applied);
  EXPECT_NE(r.message.find("virtual"), std::string::npos) << r.message;
  EXPECT_EQ(link->query(kVcanFd).mtu, 72);
  const LinkInfo missing = link->query("nocan9");
  EXPECT_FALSE(missing.exists);
  EXPECT_FALSE(link->configure("nocan9", {}).ok);
}

TEST(Vcan, OpeningAMissingInterfaceNamesIt) {
  try {
    SocketCanBus bus({.interfaces = {"nocan9"}});
    FAIL() << "expected an error";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("nocan9"), std::string::npos) << e.what();
  }
}

}  // namespace
