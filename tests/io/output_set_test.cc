#include "kinmocap/io/output_set.h"

#include "kinmocap/io/file_util.h"

#include <filesystem>
#include <fstream>
#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <set>
#include <string>
#include <sys/stat.h>
#include <unistd.h>

namespace kinmocap {
namespace {

namespace fs = std::filesystem;
using ::testing::HasSubstr;

class OutputSetTest : public ::testing::Test {
 protected:
  void SetUp() override {
    const auto* info = ::testing::UnitTest::GetInstance()->current_test_info();
    dir_ = fs::temp_directory_path() /
           ("kinmocap_output_set_" + std::string(info->name()) + "_" + std::to_string(::getpid()));
    fs::remove_all(dir_);
    fs::create_directories(dir_);
  }
  void TearDown() override { fs::remove_all(dir_); }

  static void Write(const fs::path& path, const std::string& text) {
    fs::create_directories(path.parent_path());
    std::ofstream(path, std::ios::binary) << text;
  }
  static std::string Read(const fs::path& path) {
    StatusOr<std::string> text = ReadFileToString(path);
    return text.ok() ? *text : "<" + text.status().ToString() + ">";
  }
  // Every entry below `dir`, hidden ones included, relative.
  static std::set<std::string> Tree(const fs::path& dir) {
    std::set<std::string> names;
    for (const auto& entry : fs::recursive_directory_iterator(dir))
      names.insert(fs::relative(entry.path(), dir).string());
    return names;
  }

  fs::path dir_;
};

TEST_F(OutputSetTest, CommitReplacesEveryFileTogetherAndLeavesOthersAlone) {
  const fs::path out = dir_ / "out";
  Write(out / "a.txt", "old a");
  Write(out / "sub/b.txt", "old b");
  Write(out / "stale.txt", "owned, not rewritten");
  Write(out / "mine.txt", "the user's");
  {
    StatusOr<OutputSet> set = OutputSet::Begin(out, {});
    ASSERT_TRUE(set.ok()) << set.status().ToString();
    ASSERT_TRUE(WriteFileAtomically(set->Staged("a.txt"), "new a").ok());
    ASSERT_TRUE(WriteFileAtomically(set->Staged("sub/b.txt"), "new b").ok());
    set->RemoveAtCommit("stale.txt");
    // Nothing visible has changed before the commit.
    EXPECT_EQ(Read(out / "a.txt"), "old a");
    StatusOr<std::vector<fs::path>> staged = set->StagedOutputs();
    ASSERT_TRUE(staged.ok());
    EXPECT_EQ(*staged, (std::vector<fs::path>{out / "a.txt", out / "sub/b.txt"}));
    ASSERT_TRUE(set->Commit().ok());
  }
  EXPECT_EQ(Read(out / "a.txt"), "new a");
  EXPECT_EQ(Read(out / "sub/b.txt"), "new b");
  EXPECT_EQ(Read(out / "mine.txt"), "the user's");
  EXPECT_EQ(Tree(out),
            (std::set<std::string>{"a.txt", "sub", "sub/b.txt", "mine.txt"}));  // no lock, staging, journal
}

TEST_F(OutputSetTest, AnUncommittedSetChangesNothing) {
  const fs::path out = dir_ / "out";
  Write(out / "a.txt", "old a");
  {
    StatusOr<OutputSet> set = OutputSet::Begin(out, {});
    ASSERT_TRUE(set.ok());
    ASSERT_TRUE(WriteFileAtomically(set->Staged("a.txt"), "new a").ok());
    ASSERT_TRUE(WriteFileAtomically(set->Staged("b.txt"), "new b").ok());
  }  // e.g. a later write failed
  EXPECT_EQ(Tree(out), std::set<std::string>{"a.txt"});
  EXPECT_EQ(Read(out / "a.txt"), "old a");
}

TEST_F(OutputSetTest, AFolderItCreatedIsRemovedWhenNothingWasCommitted) {
  const fs::path out = dir_ / "new/folder";
  {
    StatusOr<OutputSet> set = OutputSet::Begin(out, {});
    ASSERT_TRUE(set.ok());
    ASSERT_TRUE(WriteFileAtomically(set->Staged("a.txt"), "x").ok());
  }
  EXPECT_FALSE(fs::exists(out));
}

TEST_F(OutputSetTest, OutputsThatAreInputsLinksOrSpecialFilesAreRefused) {
  Write(dir_ / "input.kmbs", "input");
  ASSERT_EQ(::link((dir_ / "input.kmbs").c_str(), (dir_ / "hard.kmbs").c_str()), 0);
  fs::create_symlink(dir_ / "input.kmbs", dir_ / "link.kmbs");
  ASSERT_EQ(::mkfifo((dir_ / "fifo").c_str(), 0600), 0);
  fs::create_directories(dir_ / "folder");
  const std::vector<fs::path> inputs = {dir_ / "input.kmbs"};

  EXPECT_THAT(CheckOutputPath(dir_ / "input.kmbs", inputs).message(), HasSubstr("is the input"));
  EXPECT_THAT(CheckOutputPath(dir_ / "." / "input.kmbs", inputs).message(), HasSubstr("is the input"));
  EXPECT_THAT(CheckOutputPath(dir_ / "hard.kmbs", inputs).message(), HasSubstr("is the input"));
  EXPECT_THAT(CheckOutputPath(dir_ / "input.kmbs", {dir_}).message(),
              HasSubstr("is the input"));  // a folder input
  EXPECT_THAT(CheckOutputPath(dir_ / "link.kmbs", {}).message(), HasSubstr("symbolic link"));
  EXPECT_THAT(CheckOutputPath(dir_ / "fifo", {}).message(), HasSubstr("not a regular file"));
  EXPECT_THAT(CheckOutputPath(dir_ / "folder", {}).message(), HasSubstr("is a folder"));
  EXPECT_TRUE(CheckOutputPath(dir_ / "input.kmbs", {}).ok());  // an existing file that is no input
  EXPECT_TRUE(CheckOutputPath(dir_ / "absent.json", inputs).ok());

  // The same rules at the commit, whatever the command checked before.
  StatusOr<OutputSet> set = OutputSet::Begin(dir_, inputs);
  ASSERT_TRUE(set.ok());
  ASSERT_TRUE(WriteFileAtomically(set->Staged("hard.kmbs"), "overwrite").ok());
  const Status commit = set->Commit();
  EXPECT_THAT(commit.message(), HasSubstr("is the input"));
  EXPECT_EQ(Read(dir_ / "input.kmbs"), "input");
  // And the writer itself never replaces a link or a FIFO.
  EXPECT_THAT(WriteFileAtomically(dir_ / "link.kmbs", "x").message(), HasSubstr("symbolic link"));
  EXPECT_THAT(WriteFileAtomically(dir_ / "fifo", "x").message(), HasSubstr("not a regular file"));
  EXPECT_TRUE(fs::is_symlink(dir_ / "link.kmbs"));
}

TEST_F(OutputSetTest, AKilledRunsStagingFolderIsRemovedByTheNextRun) {
  const fs::path out = dir_ / "out";
  Write(out / "a.txt", "old a");
  Write(out / ".kinmocap-staging-99999-3/a.txt", "half written");
  Write(out / "a.txt.tmp-99999-7", "left by an older version");
  Write(out / "a.txt.tmp-notes", "the user's");
  StatusOr<OutputSet> set = OutputSet::Begin(out, {});
  ASSERT_TRUE(set.ok());
  EXPECT_FALSE(fs::exists(out / ".kinmocap-staging-99999-3"));
  ASSERT_TRUE(WriteFileAtomically(set->Staged("a.txt"), "new a").ok());
  EXPECT_FALSE(fs::exists(out / "a.txt.tmp-99999-7"));
  ASSERT_TRUE(set->Commit().ok());
  EXPECT_EQ(Tree(out), (std::set<std::string>{"a.txt", "a.txt.tmp-notes"}));
}

TEST_F(OutputSetTest, AnInterruptedCommitIsRefusedByReadersAndCompletedByTheNextWriter) {
  // A run killed between writing its journal (the commit point) and its last rename.
  const fs::path out = dir_ / "out";
  Write(out / "a.txt", "new a");  // already moved
  Write(out / "b.txt", "old b");
  Write(out / "gone.txt", "owned, to be removed");
  Write(out / ".kinmocap-staging-42-0/b.txt", "new b");
  Write(out / ".kinmocap-journal",
        "kinmocap journal 1\nS\t.kinmocap-staging-42-0\nM\ta.txt\nM\tb.txt\nD\tgone.txt\nE\n");

  const StatusOr<std::string> read = ReadFileToString(out / "b.txt");
  ASSERT_FALSE(read.ok());
  EXPECT_EQ(read.status().code(), StatusCode::kFailedPrecondition);
  EXPECT_THAT(read.status().message(), HasSubstr("interrupted kinmocap write"));
  EXPECT_FALSE(MappedFile::Open(out / "b.txt").ok());
  EXPECT_EQ(Read(out / "a.txt"), "new a");  // not pending any more

  StatusOr<OutputSet> set = OutputSet::Begin(out, {});
  ASSERT_TRUE(set.ok()) << set.status().ToString();
  EXPECT_EQ(Read(out / "b.txt"), "new b");
  EXPECT_FALSE(fs::exists(out / "gone.txt"));
  EXPECT_FALSE(fs::exists(out / ".kinmocap-journal"));
}

TEST_F(OutputSetTest, AnIncompleteJournalIsNotApplied) {
  const fs::path out = dir_ / "out";
  Write(out / "b.txt", "old b");
  Write(out / ".kinmocap-staging-42-0/b.txt", "new b");
  Write(out / ".kinmocap-journal",
        "kinmocap journal 1\nS\t.kinmocap-staging-42-0\nM\tb.txt\n");  // no end mark
  StatusOr<OutputSet> set = OutputSet::Begin(out, {});
  ASSERT_TRUE(set.ok());
  EXPECT_EQ(Read(out / "b.txt"), "old b");
  EXPECT_FALSE(fs::exists(out / ".kinmocap-staging-42-0"));
  EXPECT_FALSE(fs::exists(out / ".kinmocap-journal"));
}

TEST_F(OutputSetTest, OneRunAtATimePerFolder) {
  StatusOr<OutputSet> first = OutputSet::Begin(dir_, {});
  ASSERT_TRUE(first.ok());
  OutputSetOptions no_wait;
  no_wait.wait_for_lock = false;
  const StatusOr<OutputSet> second = OutputSet::Begin(dir_, {}, no_wait);
  ASSERT_FALSE(second.ok());
  EXPECT_EQ(second.status().code(), StatusCode::kUnavailable);
  EXPECT_THAT(second.status().message(), HasSubstr("in use by another kinmocap run"));
  ASSERT_TRUE(first->Commit().ok());
  EXPECT_TRUE(OutputSet::Begin(dir_, {}, no_wait).ok());  // released (and its lock file removed)
}

TEST_F(OutputSetTest, StagedPathsStayInsideTheFolder) {
  StatusOr<OutputSet> set = OutputSet::Begin(dir_, {});
  ASSERT_TRUE(set.ok());
  EXPECT_THROW(set->Staged("../escape.txt"), std::invalid_argument);
  EXPECT_THROW(set->Staged("/etc/passwd"), std::invalid_argument);
}

TEST(UserFacingMessage, HidesStagingFoldersAndTemporaryNames) {
  EXPECT_EQ(UserFacingMessage("cannot write 'out/.kinmocap-staging-12-0/fused.jsonl': writing "
                              "'out/.kinmocap-staging-12-0/fused.jsonl.kinmocap-tmp-12-1': File too large"),
            "cannot write 'out/fused.jsonl': File too large");
  EXPECT_EQ(UserFacingMessage("cannot write 'a/.kinmocap-staging-1-2/truth/x.json': renaming "
                              "'a/.kinmocap-staging-1-2/truth/x.json.kinmocap-tmp-1-3' to "
                              "'a/.kinmocap-staging-1-2/truth/x.json': No space left on device"),
            "cannot write 'a/truth/x.json': No space left on device");
  EXPECT_EQ(UserFacingMessage("calib.json: missing field 'devices'"), "calib.json: missing field 'devices'");
}

}  // namespace
}  // namespace kinmocap
