// Atomic file writes (core/atomic_file.hpp): the target is replaced only by a complete new
// file; every failure is a one-line Error naming the target and leaves the old target and no
// temporary behind.
#include <gtest/gtest.h>

#include <cerrno>
#include <filesystem>
#include <functional>
#include <stdexcept>
#include <string>

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include "core/atomic_file.hpp"
#include "core/error.hpp"
#include "core/file_io.hpp"
#include "test_util.hpp"

namespace cdacn {
namespace {

namespace fs = std::filesystem;
using testing::read_file;
using testing::TempDir;

// Runs f, which must throw Error; returns its message after checking it is one line naming
// `path`.
template <class F>
std::string error_of(F&& f, const fs::path& path) {
  try {
    f();
  } catch (const Error& e) {
    const std::string msg = e.what();
    EXPECT_NE(msg.find(path.string()), std::string::npos) << msg;
    EXPECT_EQ(msg.find('\n'), std::string::npos) << msg;
    return msg;
  }
  ADD_FAILURE() << "expected Error";
  return "";
}

// Only the target (if any) is in the directory: no temporary was left.
void expect_only(const fs::path& dir, const std::string& name) {
  for (const auto& e : fs::directory_iterator(dir))
    EXPECT_EQ(e.path().filename().string(), name) << e.path();
}

TEST(AtomicFile, WritesStringAndReplacesTheTarget) {
  TempDir dir;
  const fs::path target = dir.file("out.txt");
  write_file_atomically(target, std::string_view("first\n"));
  EXPECT_EQ(read_file(target), "first\n");
  write_file_atomically(target, std::string_view("second, longer\0bytes", 20));
  EXPECT_EQ(read_file(target), std::string("second, longer\0bytes", 20));
  expect_only(dir.path(), "out.txt");
  EXPECT_EQ(temporary_path(target), fs::path(dir.file("out.txt.tmp")));
}

TEST(AtomicFile, WriterFunctionGetsAStreamOnTheTemporary) {
  TempDir dir;
  const fs::path target = dir.file("out.txt");
  write_file_atomically(target, std::string_view("old"));
  write_file_atomically(target, [&](std::ostream& os) {
    os << "new " << 42;
    // Until the commit the old target is intact and the bytes are in the temporary.
    EXPECT_EQ(read_file(target), "old");
    EXPECT_TRUE(fs::exists(temporary_path(target)));
  });
  EXPECT_EQ(read_file(target), "new 42");
  expect_only(dir.path(), "out.txt");
}

// Replaces an existing "old" target with a writer that fails; returns the Error message after
// checking that the old target is intact and no temporary is left.
std::string failing_write(const std::function<void(std::ostream&)>& writer) {
  TempDir dir;
  const fs::path target = dir.file("out.txt");
  write_file_atomically(target, std::string_view("old"));
  const std::string msg = error_of([&] { write_file_atomically(target, writer); }, target);
  EXPECT_EQ(read_file(target), "old");
  expect_only(dir.path(), "out.txt");
  return msg;
}

TEST(AtomicFile, ThrowingWriterLeavesTheOldTargetAndNoTemporary) {
  const std::string msg = failing_write([](std::ostream& os) {
    os << "partial";
    throw std::runtime_error("the writer gave up\nsecond line");
  });
  EXPECT_NE(msg.find("the writer gave up"), std::string::npos) << msg;
}

TEST(AtomicFile, WriterThatFailsTheStreamIsAnError) {
  failing_write([](std::ostream& os) {
    os << "partial";
    os.setstate(std::ios::badbit);
  });
}

TEST(AtomicFile, MissingDirectoryIsAnError) {
  TempDir dir;
  const fs::path target = dir.path() / "missing" / "out.txt";
  error_of([&] { write_file_atomically(target, std::string_view("x")); }, target);
  EXPECT_FALSE(fs::exists(target.parent_path()));
}

TEST(AtomicFile, UnwritableDirectoryIsAnErrorAndKeepsTheOldTarget) {
  if (geteuid() == 0) GTEST_SKIP() << "root ignores directory permissions";
  TempDir dir;
  const fs::path sub = dir.path() / "ro";
  fs::create_directory(sub);
  const fs::path target = sub / "out.txt";
  write_file_atomically(target, std::string_view("old"));
  fs::permissions(sub, fs::perms::owner_read | fs::perms::owner_exec);
  error_of([&] { write_file_atomically(target, std::string_view("new")); }, target);
  fs::permissions(sub, fs::perms::owner_all);
  EXPECT_EQ(read_file(target), "old");
  expect_only(sub, "out.txt");
}

// What an unwritable directory does even to root, who ignores permission bits: /proc takes
// no new files.
TEST(AtomicFile, DirectoryThatTakesNoFilesIsAnError) {
  if (!fs::is_directory("/proc/self")) GTEST_SKIP() << "no /proc";
  const fs::path target = "/proc/cdacn-atomic-file-test";
  error_of([&] { write_file_atomically(target, std::string_view("x")); }, target);
  EXPECT_FALSE(fs::exists(target));
}

// The temporary cannot be created (here a directory is in its way): Error, old target intact,
// and what was in the way is not ours to remove.
TEST(AtomicFile, TemporaryThatCannotBeCreatedKeepsTheOldTarget) {
  TempDir dir;
  const fs::path target = dir.file("out.txt");
  write_file_atomically(target, std::string_view("old"));
  fs::create_directory(temporary_path(target));
  error_of([&] { write_file_atomically(target, std::string_view("new")); }, target);
  EXPECT_EQ(read_file(target), "old");
  EXPECT_TRUE(fs::is_directory(temporary_path(target)));
}

// A device that fails every write (/dev/full) behind a file descriptor: the first failed
// write is remembered and commit() reports it with the system's reason. (A real full disk is
// tests/core/file_io_test.cpp, FullDisk.)
TEST(AtomicFile, FailedWritesAreReportedAtCommitWithTheReason) {
  if (!fs::exists("/dev/full")) GTEST_SKIP() << "no /dev/full";
  const int fd = ::open("/dev/full", O_WRONLY);
  ASSERT_GE(fd, 0);
  FdStreamBuf buf(fd);
  std::ostream os(&buf);
  os << std::string(100000, 'x');
  EXPECT_TRUE(os.good());  // the stream never fails (LibTorch's writer would abort)
  EXPECT_EQ(buf.flush_and_error(), ENOSPC);
  ::close(fd);
}

TEST(AtomicFile, ObjectWithoutCommitLeavesNothing) {
  TempDir dir;
  const fs::path target = dir.file("out.txt");
  {
    AtomicFile f(target);
    f.stream() << "abandoned";
    EXPECT_TRUE(fs::exists(f.temporary()));
  }
  EXPECT_FALSE(fs::exists(target));
  expect_only(dir.path(), "");
  AtomicFile f(target);
  f.stream() << "kept";
  f.commit();
  EXPECT_EQ(read_file(target), "kept");
  error_of([&] { f.commit(); }, target);  // once only
  EXPECT_EQ(read_file(target), "kept");
}

// Something that is not a regular file appears under the target's name while the file is
// written: commit() refuses to rename over it and removes the temporary.
TEST(AtomicFile, ADirectoryAppearingAtTheTargetIsNotReplaced) {
  TempDir dir;
  const fs::path target = dir.file("taken");
  AtomicFile f(target);
  f.stream() << "x";
  fs::create_directory(target);
  fs::create_directory(target / "child");
  const std::string msg = error_of([&] { f.commit(); }, target);
  EXPECT_NE(msg.find("not a regular file"), std::string::npos) << msg;
  EXPECT_TRUE(fs::is_directory(target / "child"));
  EXPECT_FALSE(fs::exists(temporary_path(target)));
}

}  // namespace
}  // namespace cdacn
