// The repository's own checks (docs/design.md, "Size limits" and "Format"): this tree passes
// them, and each catches what it is for on a small tree made here.
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <string>

#include "test_util.hpp"

namespace {

namespace fs = std::filesystem;
using cdacn::testing::Process;
using cdacn::testing::run_process;
using cdacn::testing::TempDir;

const fs::path kSource = CDACN_SOURCE_DIR;

Process structure(const fs::path& root, const TempDir& scratch) {
  return run_process(
      {"/usr/bin/python3", (kSource / "scripts/check-structure.py").string(), root.string()},
      scratch.path());
}

Process format(const std::vector<std::string>& args, const TempDir& scratch) {
  std::vector<std::string> argv{"/bin/bash", (kSource / "scripts/check-format.sh").string()};
  argv.insert(argv.end(), args.begin(), args.end());
  return run_process(argv, scratch.path());
}

// A function of `lines` lines, its signature on the first and its '}' on the last.
std::string function_of(const std::string& signature, int lines) {
  std::string text = signature + " {\n";
  for (int i = 0; i < lines - 2; ++i) text += "  x += \"}{\";  // '}' {\n";
  return text + "}\n";
}

void write(const fs::path& p, const std::string& text) {
  fs::create_directories(p.parent_path());
  std::ofstream(p, std::ios::binary) << text;
}

TEST(Structure, TheTreeKeepsTheSizeLimits) {
  TempDir scratch("cdacn-structure");
  const Process p = structure(kSource, scratch);
  EXPECT_EQ(p.status, 0) << p.out << p.err;
  EXPECT_EQ(p.out, "");
}

TEST(Structure, ALongFunctionOrFileIsReportedAndTablesAreNot) {
  TempDir tree("cdacn-structure");
  write(tree.path() / "src/a/ok.cpp", "namespace x {\n" + function_of("int f(int a)", 80) + "}\n");
  write(tree.path() / "src/a/long.cpp", "namespace x {\nnamespace {\n" +
                                            function_of("int g(int a,\n      int b) const", 81) +
                                            "}\n}\n");
  write(tree.path() / "src/a/ctor.hpp",
        "struct S {\n" + function_of("  S(int v) : v_(v), w_{v}", 90) + "};\n");
  write(tree.path() / "src/train/train_config.cpp",
        function_of("ParamSet TrainConfig::params()", 120));
  std::string big;
  for (int i = 0; i < 451; ++i) big += "int v" + std::to_string(i) + " = 0;\n";
  write(tree.path() / "src/a/big.cpp", big);
  write(tree.path() / "src/a/big.hpp", big);  // headers have no file limit
  TempDir scratch("cdacn-structure");
  const Process p = structure(tree.path(), scratch);
  EXPECT_EQ(p.status, 1) << p.err;
  const auto lines = cdacn::testing::lines_of(p.out);
  ASSERT_EQ(lines.size(), 3u) << p.out;
  EXPECT_EQ(lines[0].rfind("src/a/big.cpp: 451 lines (at most 450", 0), 0u) << lines[0];
  EXPECT_EQ(lines[1].rfind("src/a/ctor.hpp:2: a function of 90 lines", 0), 0u) << lines[1];
  EXPECT_EQ(lines[2].rfind("src/a/long.cpp:4: a function of 81 lines", 0), 0u) << lines[2];
}

TEST(Format, TheTreeIsFormatted) {
  TempDir scratch("cdacn-format");
  const Process p = format({kSource.string()}, scratch);
  EXPECT_EQ(p.status, 0) << p.out << p.err;
}

TEST(Format, AnUnformattedFileIsNamedAndFixed) {
  TempDir tree("cdacn-format");
  fs::copy_file(kSource / ".clang-format", tree.path() / ".clang-format");
  write(tree.path() / "src/good.cpp", "int f() { return 1; }\n");
  write(tree.path() / "tests/bad_test.cpp", "int  g( ){return 2;}\n");
  write(tree.path() / "src/z/worse.hpp", "int  h( ) ;\n");  // every file is named, not the first
  TempDir scratch("cdacn-format");
  Process p = format({tree.path().string()}, scratch);
  EXPECT_EQ(p.status, 1);
  EXPECT_NE(p.out.find("check-format: tests/bad_test.cpp is not formatted"), std::string::npos)
      << p.out;
  EXPECT_NE(p.out.find("check-format: src/z/worse.hpp is not formatted"), std::string::npos)
      << p.out;
  EXPECT_EQ(p.out.find("good.cpp"), std::string::npos) << p.out;
  p = format({"--fix", tree.path().string()}, scratch);
  EXPECT_EQ(p.status, 0) << p.err;
  EXPECT_EQ(cdacn::testing::read_file(tree.path() / "tests/bad_test.cpp"),
            "int g() { return 2; }\n");
  p = format({tree.path().string()}, scratch);
  EXPECT_EQ(p.status, 0) << p.out;
}

TEST(Format, ATreeWithoutItsStyleIsAnError) {
  TempDir tree("cdacn-format");
  write(tree.path() / "src/a.cpp", "int f() { return 1; }\n");
  TempDir scratch("cdacn-format");
  const Process p = format({tree.path().string()}, scratch);
  EXPECT_EQ(p.status, 2);
  EXPECT_NE(p.err.find("no .clang-format in"), std::string::npos) << p.err;
}

}  // namespace
