#include "kinmocap/io/file_util.h"

#include <algorithm>
#include <filesystem>
#include <fstream>
#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <random>
#include <set>
#include <string>
#include <unistd.h>

namespace kinmocap {
namespace {

namespace fs = std::filesystem;
using ::testing::HasSubstr;

// A fresh, empty directory per test, removed afterwards.
class FileUtilTest : public ::testing::Test {
 protected:
  void SetUp() override {
    const auto* info = ::testing::UnitTest::GetInstance()->current_test_info();
    dir_ = fs::temp_directory_path() /
           ("kinmocap_file_util_" + std::string(info->name()) + "_" + std::to_string(::getpid()));
    fs::remove_all(dir_);
    fs::create_directories(dir_);
  }
  void TearDown() override { fs::remove_all(dir_); }

  std::set<std::string> Listing(const fs::path& dir) const {
    std::set<std::string> names;
    for (const auto& entry : fs::directory_iterator(dir)) names.insert(entry.path().filename().string());
    return names;
  }

  void WriteRegularFile(const fs::path& path, const std::string& text) {
    std::ofstream out(path, std::ios::binary);
    out << text;
  }

  fs::path dir_;
};

TEST_F(FileUtilTest, Nominal) {
  using namespace std::string_literals;
  const std::string bytes = "binary\0with\nnul\r\n\0\xff\xfe"s;
  ASSERT_EQ(bytes.size(), 20u);
  const fs::path path = dir_ / "out.bin";
  ASSERT_TRUE(WriteFileAtomically(path, bytes).ok());
  StatusOr<std::string> back = ReadFileToString(path);
  ASSERT_TRUE(back.ok()) << back.status().ToString();
  EXPECT_EQ(*back, bytes);
  EXPECT_EQ(Listing(dir_), std::set<std::string>{"out.bin"});  // no temporary file left
}

TEST_F(FileUtilTest, LargeFileRoundTrip) {
  std::mt19937 rng(7);
  std::string bytes(3 * 1024 * 1024 + 17, '\0');
  for (char& c : bytes) c = static_cast<char>(rng() & 0xFF);
  const fs::path path = dir_ / "large.bin";
  ASSERT_TRUE(WriteFileAtomically(path, bytes).ok());
  StatusOr<std::string> back = ReadFileToString(path);
  ASSERT_TRUE(back.ok());
  EXPECT_EQ(*back, bytes);
}

TEST_F(FileUtilTest, BufferedWriterWritesInChunksAndOnlyAtCommitAppears) {
  const fs::path path = dir_ / "rows.csv";
  StatusOr<BufferedFileWriter> file = BufferedFileWriter::Open(path);
  ASSERT_TRUE(file.ok()) << file.status().ToString();
  std::string expected;
  std::size_t largest_buffer = 0;
  for (int i = 0; i < 200000; ++i) {  // ~2.5 MB of rows
    const std::string row = std::to_string(i) + ",0.125,-3\n";
    file->text()->append(row);
    expected += row;
    largest_buffer = std::max(largest_buffer, file->text()->size());
    ASSERT_TRUE(file->Flush().ok());
  }
  EXPECT_LT(largest_buffer, BufferedFileWriter::kChunkBytes + 64);  // bounded by one chunk
  EXPECT_FALSE(fs::exists(path));                                   // not before the commit
  ASSERT_TRUE(file->Commit().ok());
  EXPECT_EQ(*ReadFileToString(path), expected);
  EXPECT_EQ(Listing(dir_), std::set<std::string>{"rows.csv"});
}

TEST_F(FileUtilTest, BufferedWriterDroppedBeforeCommitLeavesNothing) {
  const fs::path path = dir_ / "rows.csv";
  {
    StatusOr<BufferedFileWriter> file = BufferedFileWriter::Open(path);
    ASSERT_TRUE(file.ok());
    file->text()->assign(BufferedFileWriter::kChunkBytes + 1, 'x');
    ASSERT_TRUE(file->Flush().ok());  // one chunk in the temporary file
  }
  EXPECT_TRUE(Listing(dir_).empty());
}

TEST_F(FileUtilTest, EmptyFile) {
  const fs::path path = dir_ / "empty.txt";
  ASSERT_TRUE(WriteFileAtomically(path, "").ok());
  StatusOr<std::string> back = ReadFileToString(path);
  ASSERT_TRUE(back.ok());
  EXPECT_TRUE(back->empty());
}

TEST_F(FileUtilTest, ReplacesExistingFile) {
  const fs::path path = dir_ / "out.txt";
  WriteRegularFile(path, "an old and much longer content");
  ASSERT_TRUE(WriteFileAtomically(path, "new").ok());
  EXPECT_EQ(*ReadFileToString(path), "new");
  EXPECT_EQ(Listing(dir_), std::set<std::string>{"out.txt"});
}

TEST_F(FileUtilTest, UsesUmaskPermissions) {
  const fs::path path = dir_ / "perm.txt";
  ASSERT_TRUE(WriteFileAtomically(path, "x").ok());
  const mode_t mask = ::umask(0);
  ::umask(mask);
  const auto perms = static_cast<mode_t>(fs::status(path).permissions()) & 0777;
  EXPECT_EQ(perms, 0666 & ~mask);
}

TEST_F(FileUtilTest, UnwritableLocationUnderRegularFile) {
  // Tests may run as root, which ignores permission bits: a path below a regular file is
  // unwritable for everybody.
  WriteRegularFile(dir_ / "somefile", "I am a file");
  const fs::path path = dir_ / "somefile" / "sub" / "out.json";
  const Status status = WriteFileAtomically(path, "{}");
  ASSERT_FALSE(status.ok());
  EXPECT_EQ(status.code(), StatusCode::kUnavailable);
  EXPECT_THAT(status.message(), HasSubstr(path.string()));
  EXPECT_THAT(status.message(), HasSubstr("Not a directory"));
  EXPECT_EQ(Listing(dir_), std::set<std::string>{"somefile"});
}

TEST_F(FileUtilTest, MissingParentDirectory) {
  const fs::path path = dir_ / "missing" / "out.json";
  const Status status = WriteFileAtomically(path, "{}");
  ASSERT_FALSE(status.ok());
  EXPECT_THAT(status.message(), HasSubstr(path.string()));
  EXPECT_THAT(status.message(), HasSubstr("No such file or directory"));
  EXPECT_FALSE(fs::exists(dir_ / "missing"));
}

TEST_F(FileUtilTest, FailedRenameRemovesTemporaryFile) {
  // The temporary file is written and flushed, then rename() over a non-empty directory (made after the
  // writer opened: Open itself refuses a folder) fails: the temporary must be gone, the directory untouched.
  const fs::path target = dir_ / "target";
  StatusOr<AtomicFileWriter> writer = AtomicFileWriter::Open(target);
  ASSERT_TRUE(writer.ok()) << writer.status().ToString();
  fs::create_directories(target);
  WriteRegularFile(target / "keep.txt", "keep");
  ASSERT_TRUE(writer->Append("data").ok());
  const Status status = writer->Commit();
  ASSERT_FALSE(status.ok());
  EXPECT_EQ(status.code(), StatusCode::kUnavailable);
  EXPECT_THAT(status.message(), HasSubstr("renaming"));
  EXPECT_THAT(status.message(), HasSubstr(target.string()));
  EXPECT_EQ(Listing(dir_), std::set<std::string>{"target"});
  EXPECT_EQ(Listing(target), std::set<std::string>{"keep.txt"});
  EXPECT_EQ(*ReadFileToString(target / "keep.txt"), "keep");
}

TEST_F(FileUtilTest, ATargetThatIsNoRegularFileIsRefusedBeforeWriting) {
  fs::create_directories(dir_ / "folder");
  const Status status = WriteFileAtomically(dir_ / "folder", "data");
  EXPECT_EQ(status.code(), StatusCode::kInvalidArgument);
  EXPECT_THAT(status.message(), HasSubstr("it is a folder"));
  EXPECT_EQ(Listing(dir_), std::set<std::string>{"folder"});
}

TEST_F(FileUtilTest, StreamingWriterCommits) {
  const fs::path path = dir_ / "stream.txt";
  StatusOr<AtomicFileWriter> writer = AtomicFileWriter::Open(path);
  ASSERT_TRUE(writer.ok()) << writer.status().ToString();
  EXPECT_EQ(writer->temp_path().parent_path(), dir_);
  ASSERT_TRUE(writer->Append("one ").ok());
  ASSERT_TRUE(writer->Append("two").ok());
  EXPECT_FALSE(fs::exists(path));  // nothing at the target before Commit
  ASSERT_TRUE(writer->Commit().ok());
  EXPECT_EQ(*ReadFileToString(path), "one two");
  EXPECT_EQ(Listing(dir_), std::set<std::string>{"stream.txt"});
  EXPECT_EQ(writer->Append("late").code(), StatusCode::kFailedPrecondition);
  EXPECT_EQ(writer->Commit().code(), StatusCode::kFailedPrecondition);
}

TEST_F(FileUtilTest, StreamingWriterAbandonedLeavesNothing) {
  const fs::path path = dir_ / "abandoned.txt";
  WriteRegularFile(path, "previous");
  {
    StatusOr<AtomicFileWriter> writer = AtomicFileWriter::Open(path);
    ASSERT_TRUE(writer.ok());
    ASSERT_TRUE(writer->Append("partial").ok());
    EXPECT_EQ(Listing(dir_).size(), 2u);  // target + temporary
    // Moving the writer keeps one owner of the temporary file.
    AtomicFileWriter moved = std::move(writer).value();
    ASSERT_TRUE(moved.Append(" more").ok());
  }  // destroyed without Commit (an error path)
  EXPECT_EQ(Listing(dir_), std::set<std::string>{"abandoned.txt"});
  EXPECT_EQ(*ReadFileToString(path), "previous");
}

TEST_F(FileUtilTest, StreamingWriterOpenFailure) {
  WriteRegularFile(dir_ / "somefile", "x");
  const StatusOr<AtomicFileWriter> writer = AtomicFileWriter::Open(dir_ / "somefile" / "out.csv");
  ASSERT_FALSE(writer.ok());
  EXPECT_EQ(writer.status().code(), StatusCode::kUnavailable);
  EXPECT_THAT(writer.status().message(), HasSubstr("cannot create a temporary file in"));
}

TEST_F(FileUtilTest, MappedFileMatchesContent) {
  std::string bytes(100000, '\0');
  for (std::size_t i = 0; i < bytes.size(); ++i) bytes[i] = static_cast<char>(i * 7 + 3);
  ASSERT_TRUE(WriteFileAtomically(dir_ / "map.bin", bytes).ok());
  StatusOr<MappedFile> file = MappedFile::Open(dir_ / "map.bin");
  ASSERT_TRUE(file.ok()) << file.status().ToString();
  EXPECT_EQ(file->bytes(), bytes);
  MappedFile moved = std::move(file).value();  // the mapping moves with it
  EXPECT_EQ(moved.bytes(), bytes);
  // Replacing the file by rename does not disturb the mapped old content.
  ASSERT_TRUE(WriteFileAtomically(dir_ / "map.bin", "new").ok());
  EXPECT_EQ(moved.bytes(), bytes);
}

TEST_F(FileUtilTest, MappedFileEmptyMissingAndDirectory) {
  ASSERT_TRUE(WriteFileAtomically(dir_ / "empty", "").ok());
  StatusOr<MappedFile> empty = MappedFile::Open(dir_ / "empty");
  ASSERT_TRUE(empty.ok());
  EXPECT_TRUE(empty->bytes().empty());
  const StatusOr<MappedFile> missing = MappedFile::Open(dir_ / "missing");
  EXPECT_EQ(missing.status().code(), StatusCode::kNotFound);
  EXPECT_THAT(missing.status().message(), HasSubstr((dir_ / "missing").string()));
  const StatusOr<MappedFile> directory = MappedFile::Open(dir_);
  EXPECT_EQ(directory.status().code(), StatusCode::kUnavailable);
  EXPECT_THAT(directory.status().message(), HasSubstr("Is a directory"));
}

TEST_F(FileUtilTest, EmptyPathIsInvalid) {
  EXPECT_EQ(WriteFileAtomically("", "x").code(), StatusCode::kInvalidArgument);
  EXPECT_EQ(ReadFileToString("").status().code(), StatusCode::kInvalidArgument);
  EXPECT_EQ(EnsureDirectory("").code(), StatusCode::kInvalidArgument);
}

TEST_F(FileUtilTest, ReadMissingFileIsNotFound) {
  const fs::path path = dir_ / "nope.kmbs";
  const StatusOr<std::string> result = ReadFileToString(path);
  ASSERT_FALSE(result.ok());
  EXPECT_EQ(result.status().code(), StatusCode::kNotFound);
  EXPECT_THAT(result.status().message(), HasSubstr(path.string()));
  EXPECT_THAT(result.status().message(), HasSubstr("No such file or directory"));
}

TEST_F(FileUtilTest, ReadDirectoryFails) {
  const StatusOr<std::string> result = ReadFileToString(dir_);
  ASSERT_FALSE(result.ok());
  EXPECT_EQ(result.status().code(), StatusCode::kUnavailable);
  EXPECT_THAT(result.status().message(), HasSubstr("Is a directory"));
}

TEST_F(FileUtilTest, EnsureDirectoryCreatesNestedAndIsIdempotent) {
  const fs::path path = dir_ / "a" / "b" / "c";
  ASSERT_TRUE(EnsureDirectory(path).ok());
  EXPECT_TRUE(fs::is_directory(path));
  ASSERT_TRUE(EnsureDirectory(path).ok());
  EXPECT_TRUE(Listing(path).empty());  // the write probe is removed
}

TEST_F(FileUtilTest, EnsureDirectoryUnderRegularFile) {
  WriteRegularFile(dir_ / "somefile", "x");
  const fs::path path = dir_ / "somefile" / "sub";
  const Status status = EnsureDirectory(path);
  ASSERT_FALSE(status.ok());
  EXPECT_EQ(status.code(), StatusCode::kUnavailable);
  EXPECT_THAT(status.message(), HasSubstr(path.string()));
  EXPECT_THAT(status.message(), HasSubstr("Not a directory"));
}

TEST_F(FileUtilTest, EnsureDirectoryOnExistingFile) {
  WriteRegularFile(dir_ / "plain", "x");
  const Status status = EnsureDirectory(dir_ / "plain");
  ASSERT_FALSE(status.ok());
  EXPECT_EQ(status.code(), StatusCode::kUnavailable);
  EXPECT_THAT(status.message(), HasSubstr((dir_ / "plain").string()));
}

}  // namespace
}  // namespace kinmocap
