#include "core/atomic_file.h"

#include <gtest/gtest.h>

#include "core/error.h"
#include "tests/common/temp_dir.h"

namespace iaknn {
namespace {

using test::inputErrorOf;
using test::readFile;
using test::TempDir;
using ::testing::HasSubstr;

std::size_t entries(const std::filesystem::path& dir) {
  std::size_t n = 0;
  for ([[maybe_unused]] const auto& e : std::filesystem::directory_iterator(dir)) ++n;
  return n;
}

TEST(AtomicFile, TargetAppearsOnlyOnCommitWithTheWrittenContent) {
  TempDir dir;
  const auto target = dir / "out.txt";
  {
    AtomicFile f(target);
    f.stream() << "hello\n" << 42 << '\n';
    f.stream().flush();
    // Before commit only the temporary exists, next to the target.
    EXPECT_FALSE(std::filesystem::exists(target));
    EXPECT_TRUE(std::filesystem::exists(f.tempPath()));
    EXPECT_EQ(f.tempPath().parent_path(), target.parent_path());
    f.commit();
    EXPECT_FALSE(std::filesystem::exists(f.tempPath()));
  }
  ASSERT_TRUE(std::filesystem::exists(target));
  EXPECT_EQ(readFile(target), "hello\n42\n");
  EXPECT_EQ(entries(dir.path()), 1u);  // no temporary left behind
}

TEST(AtomicFile, CommitReplacesAnExistingFile) {
  TempDir dir;
  const auto target = dir.write("out.txt", "old content that is longer than the new one\n");
  writeFileAtomically(target, "new\n");
  EXPECT_EQ(readFile(target), "new\n");
  EXPECT_EQ(entries(dir.path()), 1u);
}

TEST(AtomicFile, UncommittedWriterLeavesNeitherTargetNorTemp) {
  TempDir dir;
  const auto target = dir / "never.txt";
  std::filesystem::path tmp;
  {
    AtomicFile f(target);
    tmp = f.tempPath();
    f.stream() << "partial";
    f.stream().flush();
    ASSERT_TRUE(std::filesystem::exists(tmp));
  }
  EXPECT_FALSE(std::filesystem::exists(target));
  EXPECT_FALSE(std::filesystem::exists(tmp));
  EXPECT_EQ(entries(dir.path()), 0u);
}

TEST(AtomicFile, UncommittedWriterKeepsAnExistingTargetUntouched) {
  TempDir dir;
  const auto target = dir.write("keep.txt", "original\n");
  {
    AtomicFile f(target);
    f.stream() << "replacement that is abandoned";
  }
  EXPECT_EQ(readFile(target), "original\n");
  EXPECT_EQ(entries(dir.path()), 1u);
}

TEST(AtomicFile, MissingDirectoryThrowsInputErrorNamingThePath) {
  TempDir dir;
  const auto target = dir / "no" / "such" / "dir" / "out.txt";
  const std::string msg = inputErrorOf([&] { AtomicFile f(target); });
  EXPECT_THAT(msg, HasSubstr(target.string()));
  EXPECT_FALSE(std::filesystem::exists(dir / "no"));
}

TEST(AtomicFile, ParentThatIsAFileThrowsInputError) {
  // Works even as root, where permission bits do not stop writes.
  TempDir dir;
  const auto blocker = dir.write("plainfile", "x");
  const auto target = blocker / "out.txt";
  const std::string msg = inputErrorOf([&] { writeFileAtomically(target, "content"); });
  EXPECT_THAT(msg, HasSubstr(target.string()));
  EXPECT_EQ(readFile(blocker), "x");
}

}  // namespace
}  // namespace iaknn
