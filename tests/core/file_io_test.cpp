// Checked writes, SHA-256 and the run lock (core/file_io.hpp, core/hash.hpp,
// core/run_lock.hpp): a full disk is one line naming the file and "No space left on device";
// checksums are SHA-256 as sha256sum prints it; one lock holder per run directory.
#include <gtest/gtest.h>

#include <sys/stat.h>
#include <sys/sysmacros.h>
#include <sys/wait.h>
#include <unistd.h>
#include <csignal>

#include <filesystem>
#include <fstream>
#include <string>

#include "core/atomic_file.hpp"
#include "core/error.hpp"
#include "core/file_io.hpp"
#include "core/hash.hpp"
#include "core/run_lock.hpp"
#include "test_util.hpp"

namespace cdacn {
namespace {

namespace fs = std::filesystem;
using testing::error_of;
using testing::read_file;
using testing::SmallDisk;
using testing::TempDir;

const char* const kNoSpace = "No space left on device";

TEST(Sha256, KnownDigests) {
  // FIPS 180-2 examples.
  EXPECT_EQ(sha256_hex(""), "e3b0c44298fc1c149afbf4c8996fb92427ae41e4649b934ca495991b7852b855");
  EXPECT_EQ(sha256_hex("abc"), "ba7816bf8f01cfea414140de5dae2223b00361a396177a9cb410ff61f20015ad");
  Sha256 split;
  split.update("ab").update("c");
  EXPECT_EQ(split.hex(), sha256_hex("abc"));
  TempDir dir;
  const std::string big(3 << 20, 'q');  // several read blocks
  dir.write("big", big);
  EXPECT_EQ(sha256_file(dir.file("big")), sha256_hex(big));
  EXPECT_NE(error_of([&] { sha256_file(dir.file("absent")); }).find("cannot read"),
            std::string::npos);
}

TEST(Sidecar, AcceptsItsFileAndRejectsAnyOtherBytes) {
  TempDir dir;
  const fs::path model = dir.write("model.pt", "weights");
  EXPECT_NE(error_of([&] { verify_sidecar(model); }).find("has no checksum file"),
            std::string::npos);
  write_file_atomically(checksum_sidecar(model), sidecar_line(sha256_hex("weights"), model));
  EXPECT_EQ(read_file(checksum_sidecar(model)), sha256_hex("weights") + "  model.pt\n");
  EXPECT_NO_THROW(verify_sidecar(model));
  dir.write("model.pt", "weightz");  // one byte flipped
  EXPECT_NE(error_of([&] { verify_sidecar(model); }).find("does not match its checksum"),
            std::string::npos);
  dir.write("model.pt.sha256", "garbage\n");
  EXPECT_NE(error_of([&] { verify_sidecar(model); }).find("is not a checksum line"),
            std::string::npos);
}

TEST(FullDisk, AtomicWriteIsOneLineWithTheReasonAndKeepsTheOldFile) {
  SmallDisk disk(256 * 1024);
  if (!disk.mounted()) GTEST_SKIP() << disk.skip_reason();
  const fs::path target = disk.file("out.bin");
  write_file_atomically(target, std::string_view("old"));
  disk.fill();
  const std::string big(64 * 1024, 'b');
  const std::string msg = error_of([&] { write_file_atomically(target, big); });
  EXPECT_NE(msg.find(target.string()), std::string::npos) << msg;
  EXPECT_NE(msg.find(kNoSpace), std::string::npos) << msg;
  EXPECT_EQ(msg.find('\n'), std::string::npos);
  EXPECT_EQ(read_file(target), "old");
  EXPECT_FALSE(fs::exists(temporary_path(target)));
  // A writer (LibTorch's zip writer is one) that keeps writing after the disk is full sees a
  // good stream; the error comes at commit.
  const std::string msg2 = error_of([&] {
    write_file_atomically(target, [&](std::ostream& os) {
      for (int i = 0; i < 100; ++i) os.write(big.data(), static_cast<std::streamsize>(big.size()));
      EXPECT_TRUE(os.good());
    });
  });
  EXPECT_NE(msg2.find(kNoSpace), std::string::npos) << msg2;
  disk.free_up();
  write_file_atomically(target, big);
  EXPECT_EQ(read_file(target), big);
}

TEST(FullDisk, AppendFileThrowsAtTheFirstFailedRow) {
  SmallDisk disk(128 * 1024);
  if (!disk.mounted()) GTEST_SKIP() << disk.skip_reason();
  AppendFile log(disk.file("metrics.csv"), true);
  log.write("header\n");
  log.sync();
  EXPECT_EQ(log.size(), 7u);
  disk.fill();
  const std::string msg = error_of([&] {
    for (int i = 0; i < 100000; ++i) log.write("1,2,3\n");
  });
  EXPECT_NE(msg.find("metrics.csv"), std::string::npos) << msg;
  EXPECT_NE(msg.find(kNoSpace), std::string::npos) << msg;
}

TEST(AtomicFile, RefusesToReplaceAnythingButARegularFile) {
  TempDir dir;
  fs::create_directory(dir.file("folder"));
  fs::create_symlink(dir.file("elsewhere"), dir.file("link"));
  ASSERT_EQ(::mkfifo(dir.file("pipe").c_str(), 0644), 0);
  for (const char* name : {"folder", "link", "pipe"}) {
    const std::string msg =
        error_of([&] { write_file_atomically(dir.file(name), std::string_view("x")); });
    EXPECT_NE(msg.find("not a regular file"), std::string::npos) << name << ": " << msg;
  }
  EXPECT_TRUE(fs::is_directory(dir.file("folder")));
  EXPECT_TRUE(fs::is_symlink(dir.file("link")));
  EXPECT_FALSE(fs::exists(dir.file("elsewhere")));
  EXPECT_TRUE(fs::is_fifo(dir.file("pipe")));
  // A device node (a copy of /dev/null's numbers inside our own folder: root can make one).
  if (::mknod(dir.file("null").c_str(), S_IFCHR | 0666, makedev(1, 3)) == 0) {
    const std::string msg =
        error_of([&] { write_file_atomically(dir.file("null"), std::string_view("x")); });
    EXPECT_NE(msg.find("character device"), std::string::npos) << msg;
    EXPECT_TRUE(fs::is_character_file(dir.file("null")));
  }
}

// A leftover "<target>.tmp" that is a symbolic link is removed, not written through.
TEST(AtomicFile, ALeftoverTemporaryLinkIsNotFollowed) {
  TempDir dir;
  const fs::path victim = dir.write("victim", "keep me");
  const fs::path target = dir.file("out.txt");
  fs::create_symlink(victim, temporary_path(target));
  write_file_atomically(target, std::string_view("new"));
  EXPECT_EQ(read_file(target), "new");
  EXPECT_EQ(read_file(victim), "keep me");
  EXPECT_FALSE(fs::exists(temporary_path(target)));
}

// Whether a forked process's RunLock of `dir` is refused (it exits 3) rather than taken.
bool another_process_is_refused(const fs::path& dir) {
  const pid_t child = fork();
  if (child == 0) {
    try {
      RunLock other(dir);
      _exit(0);
    } catch (const Error&) {
      _exit(3);
    }
  }
  int st = 0;
  waitpid(child, &st, 0);
  return WIFEXITED(st) && WEXITSTATUS(st) == 3;
}

TEST(RunLock, OneHolderAtATimeAndTheRefusalNamesIt) {
  TempDir dir;
  EXPECT_FALSE(RunLock::holder(dir.path()).has_value());  // no lock file yet
  {
    RunLock held(dir.path());
    EXPECT_EQ(RunLock::holder(dir.path()), ::getpid());
    const std::string msg = error_of([&] { RunLock second(dir.path()); });
    EXPECT_NE(msg.find("in use by another cdacn process (pid " + std::to_string(::getpid()) + ")"),
              std::string::npos)
        << msg;
    // Another process is refused too, and the lock is not taken by testing it.
    EXPECT_TRUE(another_process_is_refused(dir.path()));
    EXPECT_EQ(RunLock::holder(dir.path()), ::getpid());
  }
  EXPECT_FALSE(RunLock::holder(dir.path()).has_value());  // released with its holder
  RunLock again(dir.path());
  EXPECT_TRUE(fs::exists(dir.path() / RunLock::kFileName));
}

TEST(RunLock, AKilledHolderLeavesNoLock) {
  TempDir dir;
  const pid_t child = fork();
  if (child == 0) {
    RunLock held(dir.path());
    ::pause();
    _exit(0);
  }
  for (int i = 0; i < 500 && !RunLock::holder(dir.path()); ++i) ::usleep(10'000);
  EXPECT_EQ(RunLock::holder(dir.path()), child);
  ::kill(child, SIGKILL);
  waitpid(child, nullptr, 0);
  EXPECT_FALSE(RunLock::holder(dir.path()).has_value());
  EXPECT_NO_THROW(RunLock mine(dir.path()));
}

// The lock is the directory's: deleting RUN/.lock (by hand, by a cleanup script) while a run
// holds it lets no second writer in, in this process or another.
TEST(RunLock, DeletingTheLockFileLetsNoSecondWriterIn) {
  TempDir dir;
  RunLock held(dir.path());
  ASSERT_TRUE(fs::remove(dir.path() / RunLock::kFileName));
  const std::string msg = error_of([&] { RunLock second(dir.path()); });
  EXPECT_NE(msg.find("is in use by another cdacn process"), std::string::npos) << msg;
  EXPECT_EQ(RunLock::holder(dir.path()), 0);  // held; its pid is no longer recorded
  EXPECT_TRUE(another_process_is_refused(dir.path()));
  EXPECT_FALSE(fs::exists(dir.path() / RunLock::kFileName));  // the refused wrote nothing
}

TEST(RunLock, ItsOwnLockFileIsAPidAndANewline) {
  TempDir dir;
  EXPECT_TRUE(RunLock::is_cdacn_lock_file(dir.write("empty", "")));
  EXPECT_TRUE(RunLock::is_cdacn_lock_file(dir.write("pid", "12345\n")));
  EXPECT_FALSE(RunLock::is_cdacn_lock_file(dir.write("no-newline", "12345")));
  EXPECT_FALSE(RunLock::is_cdacn_lock_file(dir.write("newline", "\n")));
  EXPECT_FALSE(RunLock::is_cdacn_lock_file(dir.write("text", "make 1.2\n")));
  EXPECT_FALSE(RunLock::is_cdacn_lock_file(dir.write("long", std::string(40, '1') + "\n")));
  fs::create_symlink(dir.file("pid"), dir.file("link"));
  EXPECT_FALSE(RunLock::is_cdacn_lock_file(dir.file("link")));
  EXPECT_FALSE(RunLock::is_cdacn_lock_file(dir.path()));
  EXPECT_FALSE(RunLock::is_cdacn_lock_file(dir.file("absent")));
}

TEST(RunLock, MissingDirectoryIsAnError) {
  TempDir dir;
  EXPECT_NE(error_of([&] { RunLock l(dir.path() / "absent"); }).find("cannot lock"),
            std::string::npos);
}

}  // namespace
}  // namespace cdacn
