#include "kinmocap/io/output_set.h"

#include "kinmocap/io/file_util.h"
#include "kinmocap/util/check.h"

#include <algorithm>
#include <atomic>
#include <cctype>
#include <cerrno>
#include <csignal>
#include <cstdlib>
#include <fcntl.h>
#include <functional>
#include <mutex>
#include <optional>
#include <pthread.h>
#include <signal.h>
#include <sstream>
#include <sys/file.h>
#include <sys/stat.h>
#include <system_error>
#include <thread>
#include <unistd.h>
#include <utility>

namespace kinmocap {
namespace {

namespace fs = std::filesystem;

std::string Quoted(const fs::path& path) { return "'" + path.string() + "'"; }
std::string ErrnoMessage(int error) { return std::error_code(error, std::generic_category()).message(); }

// ---- Cleanup registry (signal handling) ----------------------------------------------------------

struct CleanupRegistry {
  std::recursive_mutex mutex;                   // recursive: Commit holds it while AtomicFileWriter registers
  std::vector<std::pair<int, fs::path>> paths;  // handle, path
  int next_handle = 0;
};

CleanupRegistry& Registry() {
  static CleanupRegistry* registry = new CleanupRegistry();  // never destroyed: used until exit
  return *registry;
}

void RemoveRegisteredPaths() {
  CleanupRegistry& registry = Registry();
  std::lock_guard<std::recursive_mutex> lock(registry.mutex);
  for (auto it = registry.paths.rbegin(); it != registry.paths.rend(); ++it) {
    std::error_code ignored;
    fs::remove_all(it->second, ignored);
  }
  registry.paths.clear();
}

// ---- File identity -------------------------------------------------------------------------------

struct FileId {
  dev_t device = 0;
  ino_t inode = 0;
  bool operator==(const FileId& other) const { return device == other.device && inode == other.inode; }
};

// Every regular file among `inputs` (folders: the regular files directly inside), with its identity.
std::vector<std::pair<FileId, fs::path>> InputIdentities(const std::vector<fs::path>& inputs) {
  std::vector<std::pair<FileId, fs::path>> ids;
  auto add = [&ids](const fs::path& path) {
    struct stat info {};
    if (::stat(path.c_str(), &info) == 0 && S_ISREG(info.st_mode))
      ids.push_back({{info.st_dev, info.st_ino}, path});
  };
  for (const fs::path& input : inputs) {
    if (input.empty()) continue;
    std::error_code error;
    if (fs::is_directory(input, error)) {
      for (const fs::directory_entry& entry : fs::directory_iterator(input, error)) add(entry.path());
    } else {
      add(input);
    }
  }
  return ids;
}

bool IsSafeRelative(const fs::path& relative) {
  if (relative.empty() || relative.is_absolute()) return false;
  for (const fs::path& part : relative) {
    if (part == "..") return false;
  }
  return true;
}

bool AllDigits(std::string_view text) {
  if (text.empty()) return false;
  for (char c : text) {
    if (c < '0' || c > '9') return false;
  }
  return true;
}

// "<name><tag><pid>-<n>": a temporary sibling of `name` left by an earlier (killed) run.
bool IsTemporaryOf(const std::string& candidate, const std::string& name, std::string_view tag) {
  const std::string prefix = name + std::string(tag);
  if (candidate.rfind(prefix, 0) != 0) return false;
  const std::string_view rest = std::string_view(candidate).substr(prefix.size());
  const std::size_t dash = rest.find('-');
  return dash != std::string_view::npos && AllDigits(rest.substr(0, dash)) &&
         AllDigits(rest.substr(dash + 1));
}

void SyncPath(const fs::path& path) {
  const int fd = ::open(path.c_str(), O_RDONLY | O_CLOEXEC);
  if (fd < 0) return;
  (void)::fsync(fd);
  (void)::close(fd);
}

// ---- Journal --------------------------------------------------------------------------------------

struct Journal {
  std::string staging;             // staging folder name inside the unit folder
  std::vector<fs::path> moves;     // relative paths: staging/rel -> rel
  std::vector<fs::path> removals;  // relative paths removed
};

std::string JournalText(const Journal& journal) {
  std::string text = "kinmocap journal 1\nS\t" + journal.staging + "\n";
  for (const fs::path& rel : journal.moves) text += "M\t" + rel.string() + "\n";
  for (const fs::path& rel : journal.removals) text += "D\t" + rel.string() + "\n";
  text += "E\n";
  return text;
}

// nullopt when absent or not a complete journal (it is written atomically, so a partial one is not ours).
std::optional<Journal> ReadJournal(const fs::path& folder) {
  StatusOr<std::string> text = internal::ReadFileToStringUnchecked(folder / kJournalName);
  if (!text.ok()) return std::nullopt;
  std::istringstream lines(*text);
  std::string line;
  if (!std::getline(lines, line) || line != "kinmocap journal 1") return std::nullopt;
  Journal journal;
  bool ended = false;
  while (std::getline(lines, line)) {
    if (line == "E") {
      ended = true;
      break;
    }
    if (line.size() < 3 || line[1] != '\t') return std::nullopt;
    const fs::path rel = line.substr(2);
    if (line[0] == 'S') {
      journal.staging = line.substr(2);
    } else if ((line[0] == 'M' || line[0] == 'D') && IsSafeRelative(rel)) {
      (line[0] == 'M' ? journal.moves : journal.removals).push_back(rel);
    } else {
      return std::nullopt;
    }
  }
  if (!ended || journal.staging.rfind(kStagingFolderPrefix, 0) != 0) return std::nullopt;
  return journal;
}

// Steps (3) and (4) of a commit; also how a later run completes an interrupted one.
Status ApplyJournal(const fs::path& folder, const Journal& journal) {
  const fs::path staging = folder / journal.staging;
  for (const fs::path& rel : journal.moves) {
    const fs::path from = staging / rel;
    const fs::path to = folder / rel;
    std::error_code error;
    if (!fs::exists(from, error)) continue;  // moved before the interruption
    fs::create_directories(to.parent_path(), error);
    if (::rename(from.c_str(), to.c_str()) != 0) {
      return UnavailableError("cannot move " + Quoted(from) + " to " + Quoted(to) + ": " +
                              ErrnoMessage(errno));
    }
  }
  for (const fs::path& rel : journal.removals) {
    const fs::path path = folder / rel;
    if (::unlink(path.c_str()) != 0 && errno != ENOENT) {
      return UnavailableError("cannot remove " + Quoted(path) + ": " + ErrnoMessage(errno));
    }
  }
  std::vector<fs::path> synced;
  for (const fs::path& rel : journal.moves) {
    const fs::path parent = (folder / rel).parent_path();
    if (std::find(synced.begin(), synced.end(), parent) == synced.end()) {
      SyncPath(parent);
      synced.push_back(parent);
    }
  }
  if (::unlink((folder / kJournalName).c_str()) != 0 && errno != ENOENT) {
    return UnavailableError("cannot remove the journal in " + Quoted(folder) + ": " + ErrnoMessage(errno));
  }
  SyncPath(folder);
  std::error_code ignored;
  fs::remove_all(staging, ignored);
  return Status::Ok();
}

std::atomic<unsigned> staging_counter{0};

}  // namespace

// ---- Public functions ------------------------------------------------------------------------------

std::string UserFacingMessage(std::string message) {
  // Drop ": writing|flushing|closing|renaming '<...>.kinmocap-tmp-P-N'[ to '<...>']" clauses.
  for (const char* verb : {": writing '", ": flushing '", ": closing '", ": renaming '"}) {
    std::size_t at;
    while ((at = message.find(verb)) != std::string::npos) {
      const std::size_t open = at + std::string(verb).size();
      const std::size_t close = message.find('\'', open);
      if (close == std::string::npos ||
          message.substr(open, close - open).find(kTemporaryTag) == std::string::npos)
        break;
      std::size_t end = close + 1;
      if (message.compare(end, 5, " to '") == 0) {
        const std::size_t second = message.find('\'', end + 5);
        if (second != std::string::npos) end = second + 1;
      }
      message.erase(at, end - at);
    }
  }
  // Drop the staging folder component: "DIR/.kinmocap-staging-P-N/x" -> "DIR/x".
  std::size_t at;
  while ((at = message.find(kStagingFolderPrefix)) != std::string::npos) {
    std::size_t end = at + std::string(kStagingFolderPrefix).size();
    while (end < message.size() &&
           (std::isdigit(static_cast<unsigned char>(message[end])) || message[end] == '-'))
      ++end;
    if (end < message.size() && message[end] == '/') ++end;
    message.erase(at, end - at);
  }
  return message;
}

int RegisterCleanupPath(const fs::path& path) {
  CleanupRegistry& registry = Registry();
  std::lock_guard<std::recursive_mutex> lock(registry.mutex);
  const int handle = registry.next_handle++;
  registry.paths.emplace_back(handle, fs::absolute(path));
  return handle;
}

void UnregisterCleanupPath(int handle) {
  if (handle < 0) return;
  CleanupRegistry& registry = Registry();
  std::lock_guard<std::recursive_mutex> lock(registry.mutex);
  for (auto it = registry.paths.begin(); it != registry.paths.end(); ++it) {
    if (it->first == handle) {
      registry.paths.erase(it);
      return;
    }
  }
}

namespace {

std::mutex& StopHandlerMutex() {
  static std::mutex mutex;
  return mutex;
}
std::function<void(int)>& StopHandler() {
  static std::function<void(int)> handler;
  return handler;
}

}  // namespace

void SetSignalStopHandler(std::function<void(int)> handler) {
  std::lock_guard<std::mutex> lock(StopHandlerMutex());
  StopHandler() = std::move(handler);
}

void InstallCleanupOnSignals() {
  ::signal(SIGXFSZ, SIG_IGN);
  sigset_t set;
  sigemptyset(&set);
  sigaddset(&set, SIGINT);
  sigaddset(&set, SIGTERM);
  sigaddset(&set, SIGHUP);
  pthread_sigmask(SIG_BLOCK, &set, nullptr);
  std::thread([set]() {
    int signal_number = 0;
    while (true) {
      if (sigwait(&set, &signal_number) != 0) return;
      // Called under the lock, so a handler is never called after SetSignalStopHandler replaced it.
      std::lock_guard<std::mutex> lock(StopHandlerMutex());
      if (!StopHandler()) break;
      StopHandler()(signal_number);  // a server stops cleanly; a signal without a handler ends the process
    }
    RemoveRegisteredPaths();
    ::signal(signal_number, SIG_DFL);
    sigset_t just;
    sigemptyset(&just);
    sigaddset(&just, signal_number);
    pthread_sigmask(SIG_UNBLOCK, &just, nullptr);
    ::raise(signal_number);
    std::_Exit(128 + signal_number);
  }).detach();
}

Status CheckOutputPath(const fs::path& output, const std::vector<fs::path>& inputs) {
  struct stat info {};
  if (::lstat(output.c_str(), &info) != 0) return Status::Ok();  // does not exist yet
  if (S_ISLNK(info.st_mode)) {
    std::error_code error;
    const fs::path target = fs::read_symlink(output, error);
    return InvalidArgumentError(
        "output " + Quoted(output) + " is a symbolic link (to " + Quoted(target) +
        "): kinmocap replaces outputs by rename, which would replace the link; name the "
        "link's target as the output instead");
  }
  if (S_ISDIR(info.st_mode)) {
    return InvalidArgumentError("output " + Quoted(output) + " is a folder; expected a file name");
  }
  if (!S_ISREG(info.st_mode)) {
    return InvalidArgumentError(
        "output " + Quoted(output) +
        " is not a regular file (a device, FIFO or socket); kinmocap writes regular files "
        "only");
  }
  const FileId id{info.st_dev, info.st_ino};
  for (const auto& [input_id, input] : InputIdentities(inputs)) {
    if (input_id == id) {
      return InvalidArgumentError("output " + Quoted(output) + " is the input " + Quoted(input) +
                                  ": kinmocap never writes over its inputs; choose another output");
    }
  }
  return Status::Ok();
}

Status CheckNotPartOfInterruptedWrite(const fs::path& path) {
  // The journal lives in the unit folder: the file's own folder or, for outputs in subfolders
  // (simulate's truth/), one or two levels up.
  fs::path folder = path.parent_path();
  for (int level = 0; level < 3; ++level) {
    const fs::path journal_path = (folder.empty() ? fs::path(".") : folder) / kJournalName;
    if (::access(journal_path.c_str(), F_OK) == 0) {
      const fs::path unit = folder.empty() ? fs::path(".") : folder;
      if (const std::optional<Journal> journal = ReadJournal(unit)) {
        std::error_code error;
        const fs::path wanted = fs::weakly_canonical(path, error);
        for (const fs::path& rel : journal->moves) {
          if (fs::weakly_canonical(unit / rel, error) == wanted &&
              fs::exists(unit / journal->staging / rel, error)) {
            return FailedPreconditionError(
                Quoted(path) + " belongs to an interrupted kinmocap write in " + Quoted(unit) +
                " (its replacement is still staged); run the command that writes " +
                "there again to complete or replace it");
          }
        }
      }
    }
    if (folder.empty() || folder == folder.root_path()) break;
    folder = folder.parent_path();
  }
  return Status::Ok();
}

StatusOr<OutputSet> OutputSet::Begin(const fs::path& folder,
                                     const std::vector<fs::path>& inputs,
                                     const OutputSetOptions& options) {
  if (folder.empty()) return InvalidArgumentError("output folder path is empty");
  OutputSet set;
  set.folder_ = folder;
  set.inputs_ = inputs;
  std::error_code error;
  set.created_folder_ = !fs::exists(folder, error);
  KINMOCAP_RETURN_IF_ERROR(EnsureDirectory(folder));

  // Lock: open, flock, and check the locked file is still the one at the path (a run finishing removes it).
  const fs::path lock_path = folder / kLockName;
  for (int attempt = 0;; ++attempt) {
    const int fd = ::open(lock_path.c_str(), O_RDWR | O_CREAT | O_CLOEXEC, 0666);
    if (fd < 0) {
      return UnavailableError("cannot lock output folder " + Quoted(folder) + ": " + ErrnoMessage(errno));
    }
    int locked = ::flock(fd, LOCK_EX | LOCK_NB);
    if (locked != 0 && errno == EWOULDBLOCK) {
      if (!options.wait_for_lock) {
        ::close(fd);
        return UnavailableError(
            "output folder " + Quoted(folder) +
            " is in use by another kinmocap run; wait for it to finish or choose another folder");
      }
      while ((locked = ::flock(fd, LOCK_EX)) != 0 && errno == EINTR) {
      }
    }
    if (locked != 0) {
      const int saved = errno;
      ::close(fd);
      return UnavailableError("cannot lock output folder " + Quoted(folder) + ": " + ErrnoMessage(saved));
    }
    struct stat held {
    }, current{};
    if (::fstat(fd, &held) == 0 && ::stat(lock_path.c_str(), &current) == 0 &&
        held.st_ino == current.st_ino && held.st_dev == current.st_dev) {
      set.lock_fd_ = fd;
      set.lock_handle_ = RegisterCleanupPath(lock_path);
      break;
    }
    ::close(fd);  // removed by the run that held it: take the new one
    if (attempt > 100) return UnavailableError("cannot lock output folder " + Quoted(folder));
  }

  // An earlier run killed in the middle of its commit: complete it first.
  if (const std::optional<Journal> journal = ReadJournal(folder)) {
    KINMOCAP_RETURN_IF_ERROR(ApplyJournal(folder, *journal));
  } else {
    ::unlink((folder / kJournalName).c_str());
  }
  // Staging folders of killed runs (nobody else can be writing here: we hold the lock).
  for (const fs::directory_entry& entry : fs::directory_iterator(folder, error)) {
    if (entry.path().filename().string().rfind(kStagingFolderPrefix, 0) == 0) {
      std::error_code ignored;
      fs::remove_all(entry.path(), ignored);
    }
  }

  set.staging_ = folder / (std::string(kStagingFolderPrefix) + std::to_string(::getpid()) + "-" +
                           std::to_string(staging_counter.fetch_add(1)));
  if (!fs::create_directory(set.staging_, error)) {
    return UnavailableError("cannot create a staging folder in " + Quoted(folder) + ": " + error.message());
  }
  set.staging_handle_ = RegisterCleanupPath(set.staging_);
  return set;
}

OutputSet::OutputSet(OutputSet&& other) noexcept
    : folder_(std::move(other.folder_)),
      staging_(std::move(other.staging_)),
      inputs_(std::move(other.inputs_)),
      removals_(std::move(other.removals_)),
      lock_fd_(std::exchange(other.lock_fd_, -1)),
      lock_handle_(std::exchange(other.lock_handle_, -1)),
      staging_handle_(std::exchange(other.staging_handle_, -1)),
      created_folder_(other.created_folder_),
      committed_(std::exchange(other.committed_, true)) {}

OutputSet& OutputSet::operator=(OutputSet&& other) noexcept {
  if (this != &other) {
    Release();
    folder_ = std::move(other.folder_);
    staging_ = std::move(other.staging_);
    inputs_ = std::move(other.inputs_);
    removals_ = std::move(other.removals_);
    lock_fd_ = std::exchange(other.lock_fd_, -1);
    lock_handle_ = std::exchange(other.lock_handle_, -1);
    staging_handle_ = std::exchange(other.staging_handle_, -1);
    created_folder_ = other.created_folder_;
    committed_ = std::exchange(other.committed_, true);
  }
  return *this;
}

OutputSet::~OutputSet() { Release(); }

void OutputSet::Release() {
  std::error_code ignored;
  if (!staging_.empty()) fs::remove_all(staging_, ignored);
  UnregisterCleanupPath(staging_handle_);
  staging_handle_ = -1;
  UnregisterCleanupPath(lock_handle_);
  lock_handle_ = -1;
  if (lock_fd_ >= 0) {
    ::unlink((folder_ / kLockName).c_str());  // while holding the lock (see Begin)
    ::close(lock_fd_);
    lock_fd_ = -1;
    if (!committed_ && created_folder_) fs::remove(folder_, ignored);  // only when empty
  }
  staging_.clear();
}

fs::path OutputSet::Staged(const fs::path& relative) {
  THROW_CHECK(IsSafeRelative(relative), "output " + relative.string() + " is not inside its folder");
  THROW_CHECK(!staging_.empty(), "output set already committed");
  const fs::path staged = staging_ / relative;
  std::error_code error;
  fs::create_directories(staged.parent_path(), error);
  // Temporary siblings of this output left by killed runs of older kinmocap versions ("NAME.tmp-PID-N").
  const fs::path final_parent = (folder_ / relative).parent_path();
  const std::string name = relative.filename().string();
  for (const fs::directory_entry& entry : fs::directory_iterator(final_parent, error)) {
    const std::string candidate = entry.path().filename().string();
    if (entry.is_regular_file(error) &&
        (IsTemporaryOf(candidate, name, ".tmp-") || IsTemporaryOf(candidate, name, kTemporaryTag))) {
      std::error_code ignored;
      fs::remove(entry.path(), ignored);
    }
  }
  return staged;
}

void OutputSet::RemoveAtCommit(const fs::path& relative) {
  THROW_CHECK(IsSafeRelative(relative), "output " + relative.string() + " is not inside its folder");
  removals_.push_back(relative);
}

StatusOr<std::vector<fs::path>> OutputSet::StagedOutputs() const {
  std::vector<fs::path> out;
  std::error_code error;
  for (auto it = fs::recursive_directory_iterator(staging_, error);
       !error && it != fs::recursive_directory_iterator();
       it.increment(error)) {
    if (it->is_regular_file()) out.push_back(folder_ / fs::relative(it->path(), staging_));
  }
  if (error) return UnavailableError("cannot list " + Quoted(staging_) + ": " + error.message());
  std::sort(out.begin(), out.end());
  return out;
}

Status OutputSet::Commit() {
  if (staging_.empty())
    return FailedPreconditionError("output set for " + Quoted(folder_) + " already committed");
  Journal journal;
  journal.staging = staging_.filename().string();
  KINMOCAP_ASSIGN_OR_RETURN(std::vector<fs::path> finals, StagedOutputs());
  for (const fs::path& final_path : finals) {
    KINMOCAP_RETURN_IF_ERROR(CheckOutputPath(final_path, inputs_));
    struct stat parent {};
    const fs::path parent_path = final_path.parent_path();
    if (::stat(parent_path.c_str(), &parent) == 0 && !S_ISDIR(parent.st_mode)) {
      return InvalidArgumentError("cannot write " + Quoted(final_path) + ": " + Quoted(parent_path) +
                                  " is not a folder");
    }
    const fs::path rel = fs::relative(final_path, folder_);
    journal.moves.push_back(rel);
    // Writers flush their own files; images and other outputs written by libraries may not have.
    SyncPath(staging_ / rel);
  }
  for (const fs::path& rel : removals_) {
    if (std::find(journal.moves.begin(), journal.moves.end(), rel) != journal.moves.end()) continue;
    struct stat info {};
    if (::lstat((folder_ / rel).c_str(), &info) != 0) continue;
    if (!S_ISREG(info.st_mode)) {
      return InvalidArgumentError("cannot remove " + Quoted(folder_ / rel) + ": not a regular file");
    }
    journal.removals.push_back(rel);
  }
  SyncPath(staging_);
  {
    // The signal handler must not remove the staged files between the commit point and the last move.
    std::lock_guard<std::recursive_mutex> hold(Registry().mutex);
    KINMOCAP_RETURN_IF_ERROR(WriteFileAtomically(folder_ / kJournalName, JournalText(journal)));
    const Status applied = ApplyJournal(folder_, journal);
    if (!applied.ok()) return applied.WithPrefix("output folder " + Quoted(folder_) + " (rerun to complete)");
  }
  committed_ = true;
  Release();
  return Status::Ok();
}

}  // namespace kinmocap
