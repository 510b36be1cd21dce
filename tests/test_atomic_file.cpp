// core/io/atomic_file: the one writer of the files FRAME hands to a user or reads back at
// restart. A write replaces the whole file or, failing, leaves it as it was, with no
// temporary file behind and an error that names the path.
#include "core/io/atomic_file.hpp"
#include "test_util.hpp"

#include <gtest/gtest.h>
#include <sys/stat.h>

#include <stdexcept>
#include <string>

using frame::write_file_atomic;
using frame::test::read_file;
using frame::test::TempDir;

TEST(AtomicFile, ReplacesTheWholeFileAndLeavesNoTemporary) {
  TempDir dir;
  const std::string p = dir.path + "/result.json";
  write_file_atomic(p, std::string(100000, 'a'));
  write_file_atomic(p, "short");
  EXPECT_EQ(read_file(p), "short");
  EXPECT_EQ(dir.files(), std::vector<std::string>{"result.json"});
  write_file_atomic(p, "");
  EXPECT_EQ(read_file(p), "");
}

TEST(AtomicFile, AFailureNamesThePathAndKeepsTheOldFile) {
  TempDir dir;
  const std::string missing = dir.path + "/no/such/dir/f";
  try {
    write_file_atomic(missing, "x");
    FAIL() << "no error for " << missing;
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find(missing), std::string::npos) << e.what();
  }
  // A directory where the file should be: the rename fails, the temporary goes.
  const std::string taken = dir.path + "/taken";
  ASSERT_EQ(::mkdir(taken.c_str(), 0755), 0);
  ASSERT_EQ(::mkdir((taken + "/inside").c_str(), 0755), 0);
  try {
    write_file_atomic(taken, "x");
    FAIL() << "no error for " << taken;
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find(taken + ": rename failed"), std::string::npos) << e.what();
  }
  EXPECT_EQ(dir.files(), std::vector<std::string>{"taken"});
}

TEST(AtomicFile, AWriterByPathGetsATemporaryWithTheSuffixBesideTheFile) {
  TempDir dir;
  const std::string p = dir.path + "/merged.pcd";
  std::string seen;
  write_file_atomic(p, [&](const std::string& tmp) {
    seen = tmp;
    std::ofstream(tmp) << "pcd";
  }, ".pcd");
  EXPECT_EQ(read_file(p), "pcd");
  EXPECT_EQ(seen.rfind(p + ".tmp.", 0), 0u) << seen;
  EXPECT_EQ(seen.substr(seen.size() - 4), ".pcd") << seen;
  EXPECT_EQ(dir.files(), std::vector<std::string>{"merged.pcd"});
}

TEST(AtomicFile, AWriterThatThrowsLeavesTheOldFileAndNoTemporary) {
  TempDir dir;
  const std::string p = dir.path + "/topdown.png";
  write_file_atomic(p, "old");
  EXPECT_THROW(write_file_atomic(p, [](const std::string& tmp) {
    std::ofstream(tmp) << "half";
    throw std::runtime_error("libpng failed");
  }), std::runtime_error);
  EXPECT_EQ(read_file(p), "old");
  EXPECT_EQ(dir.files(), std::vector<std::string>{"topdown.png"});
  // A writer that reports success but wrote nothing: no file to fsync, named in the error.
  try {
    write_file_atomic(p, [](const std::string&) {});
    FAIL() << "no error for a writer that wrote nothing";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find(p + ".tmp."), std::string::npos) << e.what();
  }
  EXPECT_EQ(read_file(p), "old");
}
