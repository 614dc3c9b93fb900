// Outputs a user can trust: a reader sees the old file or the new one, never a part, and a
// failed or killed write leaves the old one in place.
//
// AtomicFile: the new contents go into an unnamed temporary in the target's directory
// (open(2) O_TMPFILE), are written and fsync'ed, then get the target's name (linkat(2)) when
// there is no file of that name yet, or else a hidden name that is at once renamed over the
// target; then the directory is fsync'ed. A process killed while writing leaves nothing behind
// (the unnamed file vanishes with it); only a kill in the microseconds between linkat and
// rename, when a file is replaced, leaves a `.<name>.tmp.<pid>.<n>`, and the next AtomicFile of
// that name removes it (its process is gone). On a file system without O_TMPFILE the temporary
// is that named file from the start (a kill then leaves it, until the next write removes it).
// Every failed system call is a std::system_error (errno), so callers tell a failed write (disk
// full, no permission) from a refusal of what was to be written; what() reads e.g.
// "writing 'T1.csv': write failed: No space left on device".
//
// For every output of the offline tool (tables, learn state, traces it rewrites, reports,
// estimates, results) and for ilcan-rt's tables; traces that ilcan-rt records stream instead
// (rt/trace_recorder.hpp: a kill must keep what was written).
#pragma once

#include <initializer_list>
#include <string>
#include <string_view>
#include <utility>

namespace ilcan::io {

//! One file written atomically, in pieces (see above). Not copyable.
class AtomicFile {
 public:
  //! Opens the temporary next to `path`; it will keep the permissions of the file it replaces
  //! (else 0666 & ~umask). @throws std::invalid_argument for a path that names no file;
  //! std::system_error.
  explicit AtomicFile(const std::string& path);
  AtomicFile(const AtomicFile&) = delete;
  AtomicFile& operator=(const AtomicFile&) = delete;
  //! Without commit(): the temporary is removed, the target untouched.
  ~AtomicFile();

  //! Hands `data` to the kernel (write(2) until done). @throws std::system_error.
  void write(std::string_view data);
  //! fsync, rename over the target, fsync of the directory. @throws std::system_error (the
  //! temporary is then removed and the target untouched).
  void commit();

  //! The temporary as a path that opens it ("/proc/self/fd/N" while it is unnamed): for tests.
  [[nodiscard]] const std::string& temp_path() const noexcept { return temp_path_; }
  //! True when the temporary has no name (O_TMPFILE): a kill leaves nothing.
  [[nodiscard]] bool unnamed() const noexcept { return unnamed_; }
  [[nodiscard]] const std::string& path() const noexcept { return path_; }

 private:
  [[noreturn]] void fail(const char* step, int err) const;
  [[nodiscard]] std::string hidden_name() const;
  void remove_stale_temporaries() const;
  void sync_directory() const;

  std::string path_, dir_, base_;
  std::string temp_path_;  //!< opens the temporary
  std::string named_;      //!< the temporary's name in dir_ ("" while unnamed)
  int fd_ = -1;
  bool unnamed_ = false;
  bool committed_ = false;
};

//! AtomicFile(path), write(contents), commit(). @throws as AtomicFile.
void write_file_atomically(const std::string& path, std::string_view contents);

//! True when the two paths name the same file: the same inode if both exist (hard links,
//! symlinks, `./x` vs `x`), else the same normalized absolute path. For refusing an output that
//! would overwrite an input (`--out` equal to `--tables`).
[[nodiscard]] bool same_file(const std::string& a, const std::string& b);

//! Throws std::invalid_argument "<out_flag> <out>: is also <in_flag>; it would be overwritten"
//! when out names the same file as one of the inputs (flag, path); empty paths are skipped.
void refuse_output_over_input(
    const std::string& out_flag, const std::string& out,
    std::initializer_list<std::pair<std::string_view, std::string_view>> inputs);

//! A directory of results written as a whole (`ilcan experiment --out`): everything is written
//! into a new sibling `.<name>.partial.<pid>.<n>`, which commit() renames onto the target. A
//! reader sees the old tree or the new one, never new run files beside an old results.json.
//! An existing non-empty target is refused unless `replace`; then commit() swaps the trees in
//! one step (renameat2 RENAME_EXCHANGE) and removes the old one. Destroyed without commit() (a
//! failed run), the staging tree is removed; a killed process leaves it, under its own name.
class StagedDirectory {
 public:
  //! @throws std::invalid_argument for a target that is a file, or non-empty without
  //! `replace`; std::system_error when the staging directory cannot be made.
  StagedDirectory(const std::string& target, bool replace);
  StagedDirectory(const StagedDirectory&) = delete;
  StagedDirectory& operator=(const StagedDirectory&) = delete;
  ~StagedDirectory();

  //! Where to write: the staging directory (absolute).
  [[nodiscard]] const std::string& path() const noexcept { return staging_; }
  //! Puts the staged tree in place of the target. @throws as the constructor (the target is
  //! checked again), std::system_error when a rename fails.
  void commit();

 private:
  void check_target() const;

  std::string target_, parent_, staging_;
  bool replace_ = false;
  bool committed_ = false;
};

}  // namespace ilcan::io
