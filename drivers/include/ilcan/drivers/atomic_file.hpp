// Writing a whole file atomically: a new temporary file next to the target (same directory,
// `.<name>.tmp.<pid>.<n>`), write, fsync, rename over the target, fsync the directory. A reader
// sees the old file or the new one, never a part; a failed write leaves the old file untouched
// and removes the temporary. For every output the offline tool writes (tracker and estimate
// CSVs, learn state, reports, results). The tables file has its own streaming writer with a
// test seam (control/tables.hpp) that follows the same steps.
#pragma once

#include <initializer_list>
#include <string>
#include <string_view>
#include <utility>

namespace ilcan::drivers {

//! Replaces `path` by `contents` atomically (see above); the new file keeps the permissions of
//! the file it replaces (else 0666 & ~umask). @throws std::runtime_error naming the call, the
//! path and strerror.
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

}  // namespace ilcan::drivers
