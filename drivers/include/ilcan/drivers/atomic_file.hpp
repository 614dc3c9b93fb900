// Writing a whole file atomically: a new temporary file next to the target (same directory,
// `.<name>.tmp.<pid>.<n>`), write, fsync, rename over the target, fsync the directory. A reader
// sees the old file or the new one, never a part; a failed write leaves the old file untouched
// and removes the temporary. For every output the offline tool writes (tracker and estimate
// CSVs, learn state, reports, results). The tables file has its own streaming writer with a
// test seam (control/tables.hpp) that follows the same steps.
#pragma once

#include <string>
#include <string_view>

namespace ilcan::drivers {

//! Replaces `path` by `contents` atomically (see above); the new file keeps the permissions of
//! the file it replaces (else 0666 & ~umask). @throws std::runtime_error naming the call, the
//! path and strerror.
void write_file_atomically(const std::string& path, std::string_view contents);

}  // namespace ilcan::drivers
