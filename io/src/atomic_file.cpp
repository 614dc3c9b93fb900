// Atomic files and directories (atomic_file.hpp).
#include "ilcan/io/atomic_file.hpp"

#include <fcntl.h>
#include <signal.h>
#include <sys/stat.h>
#include <unistd.h>

#include <atomic>
#include <cstdio>
#include <cerrno>
#include <cstring>
#include <filesystem>
#include <stdexcept>
#include <system_error>

namespace ilcan::io {
namespace {

std::atomic<unsigned> g_counter{0};

}  // namespace

AtomicFile::AtomicFile(const std::string& path) : path_(path) {
  const std::filesystem::path target(path);
  base_ = target.filename().string();
  if (base_.empty() || base_ == "." || base_ == "..")
    throw std::invalid_argument("writing '" + path + "': expected a file path");
  dir_ = target.has_parent_path() ? target.parent_path().string() : std::string(".");
  remove_stale_temporaries();
  fd_ = ::open(dir_.c_str(), O_TMPFILE | O_WRONLY | O_CLOEXEC, 0666);
  if (fd_ >= 0) {
    unnamed_ = true;
    temp_path_ = "/proc/self/fd/" + std::to_string(fd_);
  } else if (errno == EOPNOTSUPP || errno == EISDIR || errno == EINVAL) {
    // No O_TMPFILE on this file system: a named temporary from the start.
    for (int attempt = 0; attempt < 100; ++attempt) {
      named_ = hidden_name();
      fd_ = ::open(named_.c_str(), O_WRONLY | O_CREAT | O_EXCL | O_CLOEXEC, 0666);
      if (fd_ >= 0 || errno != EEXIST) break;
    }
    temp_path_ = named_;
    if (fd_ < 0) {
      named_.clear();
      fail("creating a temporary file", errno);
    }
  } else {
    fail(("creating a temporary file in '" + dir_ + "'").c_str(), errno);
  }
  struct stat st {};
  if (::stat(path.c_str(), &st) == 0 && S_ISREG(st.st_mode) && ::fchmod(fd_, st.st_mode & 07777)) {
    const int err = errno;
    ::close(fd_);  // a throwing constructor runs no destructor: clean up here
    if (!named_.empty()) ::unlink(named_.c_str());
    fail("fchmod", err);
  }
}

void AtomicFile::remove_stale_temporaries() const {
  // ".<base>.tmp.<pid>.<n>" of a writer killed between linkat and rename: removed when that
  // process is gone (kill(pid, 0): ESRCH). Best effort: a directory that cannot be listed,
  // or a name that cannot be removed, is left as it is.
  const std::string prefix = "." + base_ + ".tmp.";
  std::error_code ec;
  for (std::filesystem::directory_iterator it(dir_, ec), end; !ec && it != end; it.increment(ec)) {
    const std::string name = it->path().filename().string();
    if (name.size() <= prefix.size() || name.compare(0, prefix.size(), prefix) != 0) continue;
    const std::size_t dot = name.find('.', prefix.size());
    if (dot == std::string::npos || dot == prefix.size()) continue;
    long pid = 0;
    bool digits = true;
    for (std::size_t i = prefix.size(); i < dot; ++i) {
      if (name[i] < '0' || name[i] > '9' || pid > 4'194'304) digits = false;
      else pid = pid * 10 + (name[i] - '0');
    }
    if (!digits || pid <= 0 || dot + 1 >= name.size()) continue;
    if (::kill(static_cast<pid_t>(pid), 0) != 0 && errno == ESRCH) ::unlink(it->path().c_str());
  }
}

std::string AtomicFile::hidden_name() const {
  return dir_ + "/." + base_ + ".tmp." + std::to_string(::getpid()) + "." +
         std::to_string(g_counter.fetch_add(1));
}

AtomicFile::~AtomicFile() {
  if (fd_ >= 0) ::close(fd_);
  if (!committed_ && !named_.empty()) ::unlink(named_.c_str());
}

void AtomicFile::fail(const char* step, int err) const {
  throw std::system_error(err, std::generic_category(),
                          "writing '" + path_ + "': " + step + " failed");
}

void AtomicFile::write(std::string_view data) {
  std::size_t off = 0;
  while (off < data.size()) {
    const ssize_t w = ::write(fd_, data.data() + off, data.size() - off);
    if (w < 0) {
      if (errno == EINTR) continue;
      fail("write", errno);
    }
    off += static_cast<std::size_t>(w);
  }
}

void AtomicFile::commit() {
  if (committed_) return;
  if (::fsync(fd_) != 0) fail("fsync", errno);
  if (unnamed_) {
    // No file there yet: the unnamed file gets the target's name in one step (nothing can be
    // left behind). linkat does not replace a file, so one that exists (or appeared since)
    // takes two: a hidden name, at once renamed over the target.
    if (::linkat(AT_FDCWD, temp_path_.c_str(), AT_FDCWD, path_.c_str(), AT_SYMLINK_FOLLOW) == 0) {
      const int fd = fd_;
      fd_ = -1;
      committed_ = true;
      if (::close(fd) != 0) fail("close", errno);
      sync_directory();
      return;
    }
    if (errno != EEXIST) fail("linkat of the temporary file", errno);
    for (int attempt = 0; attempt < 100 && named_.empty(); ++attempt) {
      const std::string name = hidden_name();
      if (::linkat(AT_FDCWD, temp_path_.c_str(), AT_FDCWD, name.c_str(), AT_SYMLINK_FOLLOW) == 0)
        named_ = name;
      else if (errno != EEXIST)
        fail("linkat of the temporary file", errno);
    }
    if (named_.empty()) fail("linkat of the temporary file", EEXIST);
  }
  const int fd = fd_;
  fd_ = -1;
  if (::close(fd) != 0) fail("close", errno);
  if (::rename(named_.c_str(), path_.c_str()) != 0) fail("rename", errno);
  committed_ = true;
  sync_directory();
}

void AtomicFile::sync_directory() const {
  const int dfd = ::open(dir_.c_str(), O_RDONLY | O_DIRECTORY | O_CLOEXEC);
  if (dfd < 0) fail("opening the directory", errno);
  const int rc = ::fsync(dfd);
  const int err = errno;
  ::close(dfd);
  // EINVAL: the file system cannot sync a directory; the rename is then as durable as it gets.
  if (rc != 0 && err != EINVAL) fail("fsync of the directory", err);
}

void write_file_atomically(const std::string& path, std::string_view contents) {
  AtomicFile f(path);
  f.write(contents);
  f.commit();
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

// ---- StagedDirectory ---------------------------------------------------------------------

namespace {

[[noreturn]] void dir_fail(const std::string& what, const std::string& path, int err) {
  throw std::system_error(err, std::generic_category(), what + " '" + path + "' failed");
}

//! Entries in a directory (0 when it does not exist).
std::size_t entries(const std::filesystem::path& dir) {
  std::error_code ec;
  if (!std::filesystem::is_directory(dir, ec)) return 0;
  std::size_t n = 0;
  for (auto it = std::filesystem::directory_iterator(dir, ec);
       !ec && it != std::filesystem::directory_iterator(); it.increment(ec))
    ++n;
  return n;
}

void fsync_dir(const std::string& dir) {
  const int dfd = ::open(dir.c_str(), O_RDONLY | O_DIRECTORY | O_CLOEXEC);
  if (dfd < 0) return;  // the rename happened; only its durability is unknown
  (void)::fsync(dfd);
  ::close(dfd);
}

}  // namespace

StagedDirectory::StagedDirectory(const std::string& target, bool replace)
    : target_(target), replace_(replace) {
  namespace fs = std::filesystem;
  const fs::path t = fs::absolute(fs::path(target)).lexically_normal();
  std::string name = t.filename().string();
  if (name.empty()) name = t.parent_path().filename().string();  // "dir/"
  if (name.empty() || name == "." || name == "..")
    throw std::invalid_argument(target + ": expected a directory path");
  parent_ = (t.filename().empty() ? t.parent_path().parent_path() : t.parent_path()).string();
  check_target();
  std::error_code ec;
  fs::create_directories(parent_, ec);
  if (ec) dir_fail("creating the directory", parent_, ec.value());
  static std::atomic<unsigned> counter{0};
  for (int attempt = 0; attempt < 100; ++attempt) {
    staging_ = parent_ + "/." + name + ".partial." + std::to_string(::getpid()) + "." +
               std::to_string(counter.fetch_add(1));
    if (::mkdir(staging_.c_str(), 0777) == 0) return;
    if (errno != EEXIST) dir_fail("creating the staging directory", staging_, errno);
  }
  dir_fail("creating the staging directory", staging_, EEXIST);
}

void StagedDirectory::check_target() const {
  namespace fs = std::filesystem;
  std::error_code ec;
  const auto st = fs::symlink_status(target_, ec);
  if (ec || st.type() == fs::file_type::not_found) return;
  if (st.type() != fs::file_type::directory)
    throw std::invalid_argument(target_ + ": exists and is not a directory");
  const std::size_t n = entries(target_);
  if (n > 0 && !replace_) {
    throw std::invalid_argument(target_ + ": exists and is not empty (" + std::to_string(n) +
                                " entries)");
  }
}

StagedDirectory::~StagedDirectory() {
  if (committed_ || staging_.empty()) return;
  std::error_code ec;
  std::filesystem::remove_all(staging_, ec);  // a failed run leaves nothing half written
}

void StagedDirectory::commit() {
  namespace fs = std::filesystem;
  if (committed_) return;
  check_target();
  std::error_code ec;
  const bool exists = fs::exists(fs::symlink_status(target_, ec));
  if (!exists || entries(target_) == 0) {
    // rename(2) replaces an empty directory atomically.
    if (::rename(staging_.c_str(), target_.c_str()) != 0)
      dir_fail("renaming '" + staging_ + "' onto", target_, errno);
    committed_ = true;
    fsync_dir(parent_);
    return;
  }
  // Swap the new tree in and the old one out in one step, then remove the old one. Where the
  // file system cannot exchange (EINVAL), two renames: a crash between them leaves both trees
  // beside the target, under their own names, and nothing mixed.
  if (::renameat2(AT_FDCWD, staging_.c_str(), AT_FDCWD, target_.c_str(), RENAME_EXCHANGE) != 0) {
    if (errno != EINVAL && errno != ENOSYS)
      dir_fail("exchanging '" + staging_ + "' with", target_, errno);
    const std::string old = staging_ + ".old";
    if (::rename(target_.c_str(), old.c_str()) != 0)
      dir_fail("moving the old results aside:", target_, errno);
    if (::rename(staging_.c_str(), target_.c_str()) != 0)
      dir_fail("renaming '" + staging_ + "' onto", target_, errno);
    committed_ = true;
    fsync_dir(parent_);
    fs::remove_all(old, ec);
    return;
  }
  committed_ = true;
  fsync_dir(parent_);
  fs::remove_all(staging_, ec);  // now the old tree
}

}  // namespace ilcan::io
