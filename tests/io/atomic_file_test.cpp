// Outputs a user can trust (issue 15, items 3-5): a file is replaced whole or not at all, a
// writer killed with SIGKILL mid-write leaves the old file and no temporary, a write that fails
// (file size limit, as on a full disk) is a std::system_error with its errno and leaves the old
// file; a results directory is swapped in whole, and a non-empty one is refused unless asked.
#include "ilcan/io/atomic_file.hpp"

#include <gtest/gtest.h>
#include <sys/inotify.h>

#include <algorithm>
#include <signal.h>
#include <sys/resource.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cerrno>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <system_error>
#include <vector>

namespace fs = std::filesystem;
using ilcan::io::AtomicFile;
using ilcan::io::StagedDirectory;
using ilcan::io::write_file_atomically;

namespace {

struct TempDir {
  fs::path path = fs::temp_directory_path() / ("ilcan-io-" + std::to_string(::getpid()) + "-" +
                                               std::to_string(counter++));
  TempDir() { fs::create_directories(path); }
  ~TempDir() { fs::remove_all(path); }
  [[nodiscard]] std::string file(const std::string& name) const { return (path / name).string(); }
  [[nodiscard]] std::vector<std::string> entries() const {
    std::vector<std::string> v;
    for (const auto& e : fs::directory_iterator(path)) v.push_back(e.path().filename().string());
    std::sort(v.begin(), v.end());
    return v;
  }
  static inline int counter = 0;
};

std::string slurp(const std::string& p) {
  std::ifstream in(p, std::ios::binary);
  std::ostringstream s;
  s << in.rdbuf();
  return s.str();
}

TEST(AtomicFile, ReplacesTheFileWholeAndKeepsItsPermissions) {
  TempDir d;
  const std::string p = d.file("out.csv");
  write_file_atomically(p, "old\n");
  ASSERT_EQ(::chmod(p.c_str(), 0640), 0);
  write_file_atomically(p, "new\n");
  EXPECT_EQ(slurp(p), "new\n");
  struct stat st {};
  ASSERT_EQ(::stat(p.c_str(), &st), 0);
  EXPECT_EQ(st.st_mode & 07777, 0640U);
  EXPECT_EQ(d.entries(), std::vector<std::string>{"out.csv"});
}

TEST(AtomicFile, UncommittedLeavesTheOldFileAndNoTemporary) {
  TempDir d;
  const std::string p = d.file("out.csv");
  write_file_atomically(p, "old\n");
  {
    AtomicFile f(p);
    f.write("half a new fi");
    EXPECT_EQ(slurp(f.temp_path()), "half a new fi");  // the temporary opens by its path
  }
  EXPECT_EQ(slurp(p), "old\n");
  EXPECT_EQ(d.entries(), std::vector<std::string>{"out.csv"});
}

// The writer killed while writing: with O_TMPFILE the temporary has no name, so nothing is
// left (the named temporary of the old writer was left behind by every such kill).
TEST(AtomicFile, AWriterKilledMidWriteLeavesTheOldFileAndNoTemporary) {
  TempDir d;
  const std::string p = d.file("tables.csv");
  write_file_atomically(p, "old\n");
  int pipefd[2];
  ASSERT_EQ(::pipe(pipefd), 0);
  const pid_t child = ::fork();
  ASSERT_GE(child, 0);
  if (child == 0) {
    AtomicFile f(p);
    f.write("part of the new file\n");
    const char c = f.unnamed() ? 'u' : 'n';
    (void)!::write(pipefd[1], &c, 1);
    ::pause();  // killed here, mid-write
    ::_exit(3);
  }
  char c = 0;
  ASSERT_EQ(::read(pipefd[0], &c, 1), 1);
  ::kill(child, SIGKILL);
  int status = 0;
  ::waitpid(child, &status, 0);
  ::close(pipefd[0]);
  ::close(pipefd[1]);
  ASSERT_TRUE(WIFSIGNALED(status));
  EXPECT_EQ(slurp(p), "old\n");
  if (c != 'u') GTEST_SKIP() << "this file system has no O_TMPFILE: the named temporary stays";
  EXPECT_EQ(d.entries(), std::vector<std::string>{"tables.csv"});
}

// A new file gets its name in one step (linkat to the target): no hidden name ever exists, so
// no kill at any moment can leave one (cli.outputs kills `ilcan learn` at random moments).
TEST(AtomicFile, ANewFileIsLinkedUnderItsNameDirectly) {
  TempDir d;
  const std::string p = d.file("T1.csv");
  AtomicFile f(p);
  if (!f.unnamed()) GTEST_SKIP() << "this file system has no O_TMPFILE";
  f.write("new\n");
  // Every name that appears in the directory during the commit (inotify).
  const int in = ::inotify_init1(IN_NONBLOCK | IN_CLOEXEC);
  ASSERT_GE(in, 0);
  ASSERT_GE(::inotify_add_watch(in, d.path.c_str(), IN_CREATE | IN_MOVED_TO), 0);
  f.commit();
  std::vector<std::string> appeared;
  alignas(inotify_event) char buf[4096];
  for (ssize_t n; (n = ::read(in, buf, sizeof buf)) > 0;)
    for (char* q = buf; q < buf + n;) {
      const auto* ev = reinterpret_cast<const inotify_event*>(q);
      appeared.emplace_back(ev->len > 0 ? ev->name : "");
      q += sizeof(inotify_event) + ev->len;
    }
  ::close(in);
  EXPECT_EQ(appeared, std::vector<std::string>{"T1.csv"});
  EXPECT_EQ(slurp(p), "new\n");
  EXPECT_EQ(d.entries(), std::vector<std::string>{"T1.csv"});
}

// What a writer killed between linkat and rename leaves (".<name>.tmp.<pid>.<n>") is removed
// by the next write of that name once its process is gone; a live writer's is not touched,
// nor another file's.
TEST(AtomicFile, TheNextWriteRemovesADeadWritersTemporary) {
  TempDir d;
  const std::string p = d.file("T1.csv");
  write_file_atomically(p, "old\n");
  const pid_t child = ::fork();
  ASSERT_GE(child, 0);
  if (child == 0) ::_exit(0);
  int status = 0;
  ::waitpid(child, &status, 0);  // its pid is now unused
  const std::string dead = d.file(".T1.csv.tmp." + std::to_string(child) + ".0");
  const std::string live = d.file(".T1.csv.tmp." + std::to_string(::getpid()) + ".7");
  const std::string other = d.file(".T2.csv.tmp." + std::to_string(child) + ".0");
  for (const std::string& q : {dead, live, other}) std::ofstream(q) << "partial";
  write_file_atomically(p, "new\n");
  EXPECT_EQ(slurp(p), "new\n");
  std::vector<std::string> want{".T1.csv.tmp." + std::to_string(::getpid()) + ".7",
                                ".T2.csv.tmp." + std::to_string(child) + ".0", "T1.csv"};
  std::sort(want.begin(), want.end());
  EXPECT_EQ(d.entries(), want);
}

// A write that fails part-way (here the file size limit, EFBIG, as ENOSPC on a full disk) is a
// std::system_error with the errno, and the old file stays. In a child: the limit is per process.
TEST(AtomicFile, AFailedWriteIsASystemErrorAndLeavesTheOldFile) {
  TempDir d;
  const std::string p = d.file("results.json");
  write_file_atomically(p, "old\n");
  const pid_t child = ::fork();
  ASSERT_GE(child, 0);
  if (child == 0) {
    ::signal(SIGXFSZ, SIG_IGN);
    const rlimit lim{4096, 4096};
    ::setrlimit(RLIMIT_FSIZE, &lim);
    try {
      write_file_atomically(p, std::string(100000, 'x'));
    } catch (const std::system_error& e) {
      const std::string w = e.what();
      const bool named = w.find("writing '" + p + "': write failed") != std::string::npos;
      ::_exit(e.code().value() == EFBIG && named ? 0 : 2);
    } catch (...) {
      ::_exit(4);
    }
    ::_exit(5);  // no error: the limit was not met
  }
  int status = 0;
  ::waitpid(child, &status, 0);
  ASSERT_TRUE(WIFEXITED(status));
  EXPECT_EQ(WEXITSTATUS(status), 0) << "2: wrong errno or message, 4: not a system_error, 5: no error";
  EXPECT_EQ(slurp(p), "old\n");
  EXPECT_EQ(d.entries(), std::vector<std::string>{"results.json"});
}

TEST(AtomicFile, AMissingDirectoryIsAClearError) {
  try {
    write_file_atomically("/nonexistent/dir/x.csv", "x");
    FAIL();
  } catch (const std::system_error& e) {
    EXPECT_EQ(e.code().value(), ENOENT);
    EXPECT_NE(std::string(e.what()).find("writing '/nonexistent/dir/x.csv': creating a temporary "
                                         "file in '/nonexistent/dir' failed: No such file"),
              std::string::npos)
        << e.what();
  }
  EXPECT_THROW(write_file_atomically("dir/", "x"), std::invalid_argument);
}

TEST(StagedDirectory, ANewDirectoryAppearsWholeOnCommit) {
  TempDir d;
  const std::string out = d.file("study");
  {
    StagedDirectory s(out, false);
    EXPECT_FALSE(fs::exists(out));
    write_file_atomically(s.path() + "/results.json", "{}\n");
    EXPECT_FALSE(fs::exists(out));  // nothing at the target until the study is complete
    s.commit();
  }
  EXPECT_EQ(slurp(out + "/results.json"), "{}\n");
  EXPECT_EQ(d.entries(), std::vector<std::string>{"study"});
}

TEST(StagedDirectory, ANonEmptyTargetIsRefusedUnlessReplaced) {
  TempDir d;
  const std::string out = d.file("study");
  fs::create_directories(out + "/old_run");
  write_file_atomically(out + "/results.json", "old\n");
  try {
    StagedDirectory s(out, false);
    FAIL() << "a non-empty --out must be refused";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("exists and is not empty (2 entries)"), std::string::npos)
        << e.what();
  }
  {
    StagedDirectory s(out, true);
    write_file_atomically(s.path() + "/results.json", "new\n");
    EXPECT_EQ(slurp(out + "/results.json"), "old\n");  // the old results stay until commit
    s.commit();
  }
  EXPECT_EQ(slurp(out + "/results.json"), "new\n");
  EXPECT_FALSE(fs::exists(out + "/old_run"));  // nothing of the old tree mixed in
  EXPECT_EQ(d.entries(), std::vector<std::string>{"study"});
}

TEST(StagedDirectory, WithoutCommitTheStagingIsRemovedAndTheOldTreeStays) {
  TempDir d;
  const std::string out = d.file("study");
  fs::create_directories(out);
  write_file_atomically(out + "/results.json", "old\n");
  {
    StagedDirectory s(out, true);
    write_file_atomically(s.path() + "/trace.log", "x\n");
  }  // a failed study
  EXPECT_EQ(slurp(out + "/results.json"), "old\n");
  EXPECT_EQ(d.entries(), std::vector<std::string>{"study"});
  write_file_atomically(d.file("file"), "x");
  EXPECT_THROW(StagedDirectory(d.file("file"), true), std::invalid_argument);
}

}  // namespace
