// Atomic whole-file writer (atomic_file.hpp).
#include "ilcan/drivers/atomic_file.hpp"

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <atomic>
#include <cerrno>
#include <cstring>
#include <filesystem>
#include <stdexcept>

namespace ilcan::drivers {
namespace {

[[noreturn]] void fail(const char* what, const std::string& path, int err) {
  throw std::runtime_error(std::string("writing '") + path + "': " + what + " failed: " +
                           std::strerror(err));
}

}  // namespace

void write_file_atomically(const std::string& path, std::string_view contents) {
  const std::filesystem::path target(path);
  const std::string base = target.filename().string();
  if (base.empty() || base == "." || base == "..")
    throw std::runtime_error("writing '" + path + "': expected a file path");
  const std::string dir =
      target.has_parent_path() ? target.parent_path().string() : std::string(".");
  static std::atomic<unsigned> counter{0};
  std::string tmp;
  int fd = -1;
  for (int attempt = 0; attempt < 100 && fd < 0; ++attempt) {
    tmp = dir + "/." + base + ".tmp." + std::to_string(::getpid()) + "." +
          std::to_string(counter.fetch_add(1));
    fd = ::open(tmp.c_str(), O_WRONLY | O_CREAT | O_EXCL | O_CLOEXEC, 0666);
    if (fd < 0 && errno != EEXIST) break;
  }
  if (fd < 0) fail("creating a temporary file", path, errno);
  const auto abandon = [&](const char* what) {
    const int err = errno;
    ::close(fd);
    ::unlink(tmp.c_str());
    fail(what, path, err);
  };
  struct stat st {};
  if (::stat(path.c_str(), &st) == 0 && S_ISREG(st.st_mode) && ::fchmod(fd, st.st_mode & 07777))
    abandon("fchmod");
  std::size_t off = 0;
  while (off < contents.size()) {
    const ssize_t w = ::write(fd, contents.data() + off, contents.size() - off);
    if (w < 0) {
      if (errno == EINTR) continue;
      abandon("write");
    }
    off += static_cast<std::size_t>(w);
  }
  if (::fsync(fd) != 0) abandon("fsync");
  if (::close(fd) != 0) {
    const int err = errno;
    ::unlink(tmp.c_str());
    fail("close", path, err);
  }
  if (::rename(tmp.c_str(), path.c_str()) != 0) {
    const int err = errno;
    ::unlink(tmp.c_str());
    fail("rename", path, err);
  }
  const int dfd = ::open(dir.c_str(), O_RDONLY | O_DIRECTORY | O_CLOEXEC);
  if (dfd < 0) fail("opening the directory", path, errno);
  const int rc = ::fsync(dfd);
  const int err = errno;
  ::close(dfd);
  if (rc != 0 && err != EINVAL) fail("fsync of the directory", path, err);
}

bool same_file(const std::string& a, const std::string& b) {
  namespace fs = std::filesystem;
  std::error_code ea, eb, ee;
  if (fs::exists(a, ea) && fs::exists(b, eb)) {
    const bool same = fs::equivalent(a, b, ee);
    if (!ee) return same;
  }
  const fs::path pa = fs::weakly_canonical(fs::absolute(a, ea), ea);
  const fs::path pb = fs::weakly_canonical(fs::absolute(b, eb), eb);
  return pa.lexically_normal() == pb.lexically_normal();
}

void refuse_output_over_input(
    const std::string& out_flag, const std::string& out,
    std::initializer_list<std::pair<std::string_view, std::string_view>> inputs) {
  if (out.empty()) return;
  for (const auto& [flag, path] : inputs) {
    if (path.empty()) continue;
    if (same_file(out, std::string(path)))
      throw std::invalid_argument(out_flag + " " + out + ": is also " + std::string(flag) + " (" +
                                  std::string(path) +
                                  "); it would be overwritten — give another output path");
  }
}

}  // namespace ilcan::drivers
