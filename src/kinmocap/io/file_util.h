// File: file_util.h
// -----------------------------------------------------------------------------
// Whole-file reads and crash-safe writes for every io/ format. A write never
// leaves a half-written output: the bytes go to a temporary file in the same
// directory ("<name>.kinmocap-tmp-<pid>-<n>"), which is flushed to disk (fsync),
// closed and renamed over the target; on any failure (or SIGINT / SIGTERM, see
// output_set.h) the temporary file is removed and the target is untouched. A
// target that exists must be a regular file (never a link, device or FIFO).
// Errors name the path and the operating-system error. Commands write through
// OutputSet (output_set.h), which makes all of a command's files one unit.
//
// Example:
//   KINMOCAP_RETURN_IF_ERROR(EnsureDirectory(out_dir));
//   KINMOCAP_RETURN_IF_ERROR(WriteFileAtomically(out_dir / "calib.json", text));
//   KINMOCAP_ASSIGN_OR_RETURN(std::string bytes, ReadFileToString(out_dir / "calib.json"));
#pragma once

#include "kinmocap/util/status.h"

#include <filesystem>
#include <string>
#include <string_view>

namespace kinmocap {

// Temporary files are named "<target><kTemporaryTag><pid>-<n>".
inline constexpr char kTemporaryTag[] = ".kinmocap-tmp-";

// Writes `bytes` to `path` atomically (temporary file + fsync + rename; the directory is
// fsynced too). Replaces an existing file. The parent directory must exist. The new
// file gets the usual permissions (0666 minus the umask).
// Errors (kUnavailable, kInvalidArgument for an empty path), e.g.
// "cannot write 'out/sub/calib.json': cannot create a temporary file in 'out/sub': Not a directory".
Status WriteFileAtomically(const std::filesystem::path& path, std::string_view bytes);

// The same, streamed: Open() creates the temporary file, Append() adds bytes, Commit() does
// fsync + close + rename. Destroying (or moving over) a writer that was not committed removes
// the temporary file, so an error anywhere between Open and Commit leaves nothing behind. After
// a failed Append or Commit the writer is closed (its temporary file already removed).
//
//   KINMOCAP_ASSIGN_OR_RETURN(AtomicFileWriter writer, AtomicFileWriter::Open(path));
//   for (...) KINMOCAP_RETURN_IF_ERROR(writer.Append(chunk));
//   KINMOCAP_RETURN_IF_ERROR(writer.Commit());
class AtomicFileWriter {
 public:
  static StatusOr<AtomicFileWriter> Open(const std::filesystem::path& path);

  AtomicFileWriter(AtomicFileWriter&& other) noexcept;
  AtomicFileWriter& operator=(AtomicFileWriter&& other) noexcept;
  AtomicFileWriter(const AtomicFileWriter&) = delete;
  AtomicFileWriter& operator=(const AtomicFileWriter&) = delete;
  ~AtomicFileWriter();

  Status Append(std::string_view bytes);
  Status Commit();

  const std::filesystem::path& path() const { return path_; }
  const std::filesystem::path& temp_path() const { return temp_path_; }

 private:
  AtomicFileWriter() = default;
  void Abandon();
  Status Fail(const std::string& what, int error);

  std::filesystem::path path_;
  std::filesystem::path temp_path_;
  int fd_ = -1;
  int cleanup_handle_ = -1;  // RegisterCleanupPath(temp_path_) while the temporary file exists
};

// An AtomicFileWriter for text made in small pieces (CSV rows): the pieces are appended to text() and
// written in chunks of at least kChunkBytes by Flush() (cheap when the chunk is not full) and by
// Commit(), so a long take is written as it is made in bounded memory.
//
//   KINMOCAP_ASSIGN_OR_RETURN(BufferedFileWriter file, BufferedFileWriter::Open(path));
//   for (...) { AppendRow(row, file.text()); KINMOCAP_RETURN_IF_ERROR(file.Flush()); }
//   KINMOCAP_RETURN_IF_ERROR(file.Commit());
class BufferedFileWriter {
 public:
  static constexpr std::size_t kChunkBytes = std::size_t{1} << 20;

  static StatusOr<BufferedFileWriter> Open(const std::filesystem::path& path);

  std::string* text() { return &text_; }
  // Writes text() once it holds kChunkBytes or more.
  Status Flush();
  // Writes the rest and commits (AtomicFileWriter::Commit).
  Status Commit();

  const std::filesystem::path& path() const { return file_.path(); }

 private:
  explicit BufferedFileWriter(AtomicFileWriter file) : file_(std::move(file)) {}
  AtomicFileWriter file_;
  std::string text_;
};

// The whole file as bytes. kNotFound when it does not exist; kUnavailable when it cannot be
// read (permissions, a directory, an I/O error); kFailedPrecondition when the file is the target of an
// interrupted kinmocap commit (output_set.h). Messages name the path and the OS error. Opens read-only.
StatusOr<std::string> ReadFileToString(const std::filesystem::path& path);

namespace internal {
// ReadFileToString without the interrupted-commit check (for the journal itself).
StatusOr<std::string> ReadFileToStringUnchecked(const std::filesystem::path& path);
}  // namespace internal

// A whole file mapped read-only into memory (mmap, pages populated up front): no copy, for
// large binary inputs (body streams). Falls back to reading into memory for files that cannot
// be mapped (empty files, pipes). The bytes stay valid while the MappedFile lives; kinmocap's
// writers replace files by rename, which leaves a mapped old file intact (another program
// truncating the file while it is mapped would fault the reader). Errors as ReadFileToString.
class MappedFile {
 public:
  enum class Access {
    kWhole,       // pages populated up front (the file is read whole)
    kSequential,  // pages read as touched, read-ahead; DropRange releases what was read
  };
  static StatusOr<MappedFile> Open(const std::filesystem::path& path, Access access = Access::kWhole);

  // Releases the pages of bytes [begin, end) (from the page holding `begin`) from this process's memory
  // (madvise MADV_DONTNEED): a reader streaming through a large file keeps its resident memory bounded. The
  // bytes stay readable (touching them again reads them from the file). No effect on the in-memory fallback.
  void DropRange(std::size_t begin, std::size_t end);

  MappedFile() = default;  // no file: empty bytes

  MappedFile(MappedFile&& other) noexcept;
  MappedFile& operator=(MappedFile&& other) noexcept;
  MappedFile(const MappedFile&) = delete;
  MappedFile& operator=(const MappedFile&) = delete;
  ~MappedFile();

  std::string_view bytes() const {
    return mapped_ ? std::string_view(static_cast<const char*>(mapped_), size_) : copy_;
  }

 private:
  void Release();

  void* mapped_ = nullptr;  // mmap'ed region, or nullptr when copy_ holds the bytes
  std::size_t size_ = 0;
  std::string copy_;
};

// Creates `path` and its missing parents, then checks that a file can be created in it (by
// creating and removing a probe file, so it also works for root and read-only mounts).
// kUnavailable with a message naming the path, e.g.
// "output folder 'a.txt/out' cannot be created: Not a directory".
Status EnsureDirectory(const std::filesystem::path& path);

}  // namespace kinmocap
