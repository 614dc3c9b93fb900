// Running can-utils and other programs from the vcan tests: a shell command in the background
// (its pid) or to completion (its exit status; 128 + signal when killed).
#pragma once

#include <spawn.h>
#include <sys/wait.h>

#include <string>

extern char** environ;

namespace ilcan::test {

inline pid_t spawn_shell(const std::string& cmd) {
  pid_t pid = 0;
  const char* argv[] = {"/bin/sh", "-c", cmd.c_str(), nullptr};
  if (posix_spawn(&pid, "/bin/sh", nullptr, nullptr, const_cast<char**>(argv), environ) != 0)
    return -1;
  return pid;
}

inline int wait_exit(pid_t pid) {
  int status = 0;
  if (waitpid(pid, &status, 0) != pid) return -1;
  return WIFEXITED(status) ? WEXITSTATUS(status) : 128 + WTERMSIG(status);
}

inline int run_shell(const std::string& cmd) { return wait_exit(spawn_shell(cmd)); }

}  // namespace ilcan::test
