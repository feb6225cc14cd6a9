#include "kinmocap/io/file_util.h"

#include "kinmocap/io/output_set.h"

#include <algorithm>
#include <atomic>
#include <cerrno>
#include <fcntl.h>
#include <string>
#include <sys/mman.h>
#include <sys/stat.h>
#include <system_error>
#include <unistd.h>

namespace kinmocap {
namespace {

std::string ErrnoMessage(int error) { return std::error_code(error, std::generic_category()).message(); }

std::string Quoted(const std::filesystem::path& path) {
  std::string out;
  out += '\'';
  out += path.string();
  out += '\'';
  return out;
}

// Process-wide counter so concurrent writers in one process never pick the same temporary name.
std::atomic<unsigned> temp_counter{0};

std::filesystem::path ParentOrDot(const std::filesystem::path& path) {
  const std::filesystem::path parent = path.parent_path();
  return parent.empty() ? std::filesystem::path(".") : parent;
}

// Creates a new file next to `path` that did not exist before. Returns the descriptor or -errno.
int CreateUniqueSibling(const std::filesystem::path& path, const char* tag, std::filesystem::path* created) {
  constexpr int kAttempts = 100;
  int error = EEXIST;
  for (int attempt = 0; attempt < kAttempts; ++attempt) {
    const std::string name = path.filename().string() + tag + std::to_string(::getpid()) + "-" +
                             std::to_string(temp_counter.fetch_add(1));
    const std::filesystem::path candidate = path.parent_path() / name;
    const int fd = ::open(candidate.c_str(), O_WRONLY | O_CREAT | O_EXCL | O_CLOEXEC, 0666);
    if (fd >= 0) {
      *created = candidate;
      return fd;
    }
    error = errno;
    if (error != EEXIST) break;
  }
  return -error;
}

void SyncDirectory(const std::filesystem::path& directory) {
  // Best effort: makes the rename durable; some file systems do not support it.
  const int fd = ::open(directory.c_str(), O_RDONLY | O_DIRECTORY | O_CLOEXEC);
  if (fd < 0) return;
  (void)::fsync(fd);
  (void)::close(fd);
}

}  // namespace

StatusOr<AtomicFileWriter> AtomicFileWriter::Open(const std::filesystem::path& path) {
  if (path.empty()) return InvalidArgumentError("cannot write a file with an empty path");
  if (!path.has_filename()) return InvalidArgumentError("cannot write " + Quoted(path) + ": not a file name");
  struct stat existing {};
  if (::lstat(path.c_str(), &existing) == 0 && !S_ISREG(existing.st_mode)) {
    return InvalidArgumentError("cannot write " + Quoted(path) + ": " +
                                (S_ISLNK(existing.st_mode) ? "it is a symbolic link (name its target instead)"
                                 : S_ISDIR(existing.st_mode)
                                     ? "it is a folder"
                                     : "it is not a regular file (a device, FIFO or socket)"));
  }
  AtomicFileWriter writer;
  writer.path_ = path;
  writer.fd_ = CreateUniqueSibling(path, kTemporaryTag, &writer.temp_path_);
  if (writer.fd_ < 0) {
    const int error = -writer.fd_;
    writer.fd_ = -1;
    return UnavailableError("cannot write " + Quoted(path) + ": cannot create a temporary file in " +
                            Quoted(ParentOrDot(path)) + ": " + ErrnoMessage(error));
  }
  writer.cleanup_handle_ = RegisterCleanupPath(writer.temp_path_);
  return writer;
}

AtomicFileWriter::AtomicFileWriter(AtomicFileWriter&& other) noexcept
    : path_(std::move(other.path_)),
      temp_path_(std::move(other.temp_path_)),
      fd_(other.fd_),
      cleanup_handle_(other.cleanup_handle_) {
  other.fd_ = -1;
  other.cleanup_handle_ = -1;
}

AtomicFileWriter& AtomicFileWriter::operator=(AtomicFileWriter&& other) noexcept {
  if (this != &other) {
    Abandon();
    path_ = std::move(other.path_);
    temp_path_ = std::move(other.temp_path_);
    fd_ = other.fd_;
    cleanup_handle_ = other.cleanup_handle_;
    other.fd_ = -1;
    other.cleanup_handle_ = -1;
  }
  return *this;
}

AtomicFileWriter::~AtomicFileWriter() { Abandon(); }

void AtomicFileWriter::Abandon() {
  if (fd_ < 0) return;
  ::close(fd_);
  ::unlink(temp_path_.c_str());
  fd_ = -1;
  UnregisterCleanupPath(cleanup_handle_);
  cleanup_handle_ = -1;
}

Status AtomicFileWriter::Fail(const std::string& what, int error) {
  Abandon();
  return UnavailableError("cannot write " + Quoted(path_) + ": " + what + ": " + ErrnoMessage(error));
}

Status AtomicFileWriter::Append(std::string_view bytes) {
  if (fd_ < 0) return FailedPreconditionError("cannot write " + Quoted(path_) + ": writer is closed");
  const char* data = bytes.data();
  std::size_t left = bytes.size();
  while (left > 0) {
    const ssize_t written = ::write(fd_, data, left);
    if (written < 0) {
      if (errno == EINTR) continue;
      return Fail("writing " + Quoted(temp_path_), errno);
    }
    data += written;
    left -= static_cast<std::size_t>(written);
  }
  return Status::Ok();
}

Status AtomicFileWriter::Commit() {
  if (fd_ < 0) return FailedPreconditionError("cannot write " + Quoted(path_) + ": writer is closed");
  if (::fsync(fd_) != 0) return Fail("flushing " + Quoted(temp_path_), errno);
  const int fd = fd_;
  fd_ = -1;
  struct Unregister {
    int* handle;
    ~Unregister() {
      UnregisterCleanupPath(*handle);
      *handle = -1;
    }
  } unregister{&cleanup_handle_};
  if (::close(fd) != 0) {
    const int error = errno;
    ::unlink(temp_path_.c_str());
    return UnavailableError("cannot write " + Quoted(path_) + ": closing " + Quoted(temp_path_) + ": " +
                            ErrnoMessage(error));
  }
  if (::rename(temp_path_.c_str(), path_.c_str()) != 0) {
    const int error = errno;
    ::unlink(temp_path_.c_str());
    return UnavailableError("cannot write " + Quoted(path_) + ": renaming " + Quoted(temp_path_) + " to " +
                            Quoted(path_) + ": " + ErrnoMessage(error));
  }
  SyncDirectory(ParentOrDot(path_));
  return Status::Ok();
}

StatusOr<BufferedFileWriter> BufferedFileWriter::Open(const std::filesystem::path& path) {
  KINMOCAP_ASSIGN_OR_RETURN(AtomicFileWriter file, AtomicFileWriter::Open(path));
  return BufferedFileWriter(std::move(file));
}

Status BufferedFileWriter::Flush() {
  if (text_.size() < kChunkBytes) return Status::Ok();
  KINMOCAP_RETURN_IF_ERROR(file_.Append(text_));
  text_.clear();
  return Status::Ok();
}

Status BufferedFileWriter::Commit() {
  KINMOCAP_RETURN_IF_ERROR(file_.Append(text_));
  text_.clear();
  return file_.Commit();
}

Status WriteFileAtomically(const std::filesystem::path& path, std::string_view bytes) {
  KINMOCAP_ASSIGN_OR_RETURN(AtomicFileWriter writer, AtomicFileWriter::Open(path));
  KINMOCAP_RETURN_IF_ERROR(writer.Append(bytes));
  return writer.Commit();
}

StatusOr<std::string> ReadFileToString(const std::filesystem::path& path) {
  if (path.empty()) return InvalidArgumentError("cannot read a file with an empty path");
  KINMOCAP_RETURN_IF_ERROR(CheckNotPartOfInterruptedWrite(path));
  return internal::ReadFileToStringUnchecked(path);
}

StatusOr<std::string> internal::ReadFileToStringUnchecked(const std::filesystem::path& path) {
  if (path.empty()) return InvalidArgumentError("cannot read a file with an empty path");
  const std::string prefix = "cannot read " + Quoted(path) + ": ";
  const int fd = ::open(path.c_str(), O_RDONLY | O_CLOEXEC);
  if (fd < 0) {
    const int error = errno;
    if (error == ENOENT) return NotFoundError(prefix + ErrnoMessage(error));
    return UnavailableError(prefix + ErrnoMessage(error));
  }
  struct stat info {};
  if (::fstat(fd, &info) != 0) {
    const int error = errno;
    ::close(fd);
    return UnavailableError(prefix + ErrnoMessage(error));
  }
  if (S_ISDIR(info.st_mode)) {
    ::close(fd);
    return UnavailableError(prefix + ErrnoMessage(EISDIR));
  }
  std::string bytes;
  // Regular files: one read of the known size; pipes and /proc files report 0 and grow as read.
  std::size_t capacity = info.st_size > 0 ? static_cast<std::size_t>(info.st_size) + 1 : 4096;
  bytes.resize(capacity);
  std::size_t size = 0;
  while (true) {
    if (size == bytes.size()) bytes.resize(bytes.size() * 2);
    const ssize_t got = ::read(fd, bytes.data() + size, bytes.size() - size);
    if (got < 0) {
      if (errno == EINTR) continue;
      const int error = errno;
      ::close(fd);
      return UnavailableError(prefix + ErrnoMessage(error));
    }
    if (got == 0) break;
    size += static_cast<std::size_t>(got);
  }
  ::close(fd);
  bytes.resize(size);
  return bytes;
}

StatusOr<MappedFile> MappedFile::Open(const std::filesystem::path& path, Access access) {
  if (path.empty()) return InvalidArgumentError("cannot read a file with an empty path");
  KINMOCAP_RETURN_IF_ERROR(CheckNotPartOfInterruptedWrite(path));
  const std::string prefix = "cannot read " + Quoted(path) + ": ";
  const int fd = ::open(path.c_str(), O_RDONLY | O_CLOEXEC);
  if (fd < 0) {
    const int error = errno;
    if (error == ENOENT) return NotFoundError(prefix + ErrnoMessage(error));
    return UnavailableError(prefix + ErrnoMessage(error));
  }
  struct stat info {};
  const bool regular = ::fstat(fd, &info) == 0 && S_ISREG(info.st_mode) && info.st_size > 0;
  MappedFile file;
  if (regular) {
    const int flags = access == Access::kWhole ? MAP_PRIVATE | MAP_POPULATE : MAP_PRIVATE;
    void* mapped = ::mmap(nullptr, static_cast<std::size_t>(info.st_size), PROT_READ, flags, fd, 0);
    if (mapped != MAP_FAILED) {
      if (access == Access::kSequential)
        ::madvise(mapped, static_cast<std::size_t>(info.st_size), MADV_SEQUENTIAL);
      file.mapped_ = mapped;
      file.size_ = static_cast<std::size_t>(info.st_size);
    }
  }
  ::close(fd);
  if (file.mapped_ == nullptr) {
    KINMOCAP_ASSIGN_OR_RETURN(file.copy_, ReadFileToString(path));
  }
  return file;
}

MappedFile::MappedFile(MappedFile&& other) noexcept
    : mapped_(other.mapped_), size_(other.size_), copy_(std::move(other.copy_)) {
  other.mapped_ = nullptr;
  other.size_ = 0;
}

MappedFile& MappedFile::operator=(MappedFile&& other) noexcept {
  if (this != &other) {
    Release();
    mapped_ = other.mapped_;
    size_ = other.size_;
    copy_ = std::move(other.copy_);
    other.mapped_ = nullptr;
    other.size_ = 0;
  }
  return *this;
}

MappedFile::~MappedFile() { Release(); }

void MappedFile::Release() {
  if (mapped_ != nullptr) ::munmap(mapped_, size_);
  mapped_ = nullptr;
  size_ = 0;
}

void MappedFile::DropRange(std::size_t begin, std::size_t end) {
  if (mapped_ == nullptr) return;
  static const std::size_t page = static_cast<std::size_t>(::sysconf(_SC_PAGESIZE));
  const std::size_t first = begin / page * page;  // a page still partly needed is read again if touched
  const std::size_t last = std::min(end, size_) / page * page;
  if (last <= first) return;
  ::madvise(static_cast<char*>(mapped_) + first, last - first, MADV_DONTNEED);
}

Status EnsureDirectory(const std::filesystem::path& path) {
  if (path.empty()) return InvalidArgumentError("output folder path is empty");
  std::error_code error;
  std::filesystem::create_directories(path, error);
  if (error) {
    return UnavailableError("output folder " + Quoted(path) + " cannot be created: " + error.message());
  }
  if (!std::filesystem::is_directory(path, error)) {
    return UnavailableError("output folder " + Quoted(path) + " is not a directory");
  }
  std::filesystem::path probe_path;
  const int fd = CreateUniqueSibling(path / ".kinmocap-write-probe", "-", &probe_path);
  if (fd < 0) {
    return UnavailableError("output folder " + Quoted(path) + " is not writable: " + ErrnoMessage(-fd));
  }
  ::close(fd);
  ::unlink(probe_path.c_str());
  return Status::Ok();
}

}  // namespace kinmocap
