// File: output_set.h
// -----------------------------------------------------------------------------
// A command's outputs as one unit. Every file a command writes into its output
// folder is first written into a staging folder inside it
// ("DIR/.kinmocap-staging-<pid>-<n>/", same layout, same file system) and moved
// into place together at Commit(). So an interrupted or failed run leaves
// either the complete old outputs or the complete new ones, and files the
// command does not own are never touched.
//
// Commit, like a file system's journal: (1) every staged file is complete and
// fsynced; (2) the list of moves is written to "DIR/.kinmocap-journal"
// (atomically: the commit point); (3) the files are renamed into place; (4) the
// journal is removed. A run killed during (3) — a few microseconds — leaves the
// journal: the next run that writes into DIR completes the moves before
// anything else, and readers refuse the affected files until then
// (CheckNotPartOfInterruptedWrite). A run killed before (2) leaves only its
// staging folder, which the next run writing into DIR removes.
//
// One run at a time per folder: Begin() takes an exclusive lock (flock on
// "DIR/.kinmocap.lock", removed again at the end) and waits for another run
// holding it. SIGINT / SIGTERM / SIGHUP remove the staging folders of this
// process (InstallCleanupOnSignals, called once by main).
//
// Safety rules (CheckOutputPath): an output must not be one of the command's
// inputs (same device and inode, so hard links and other spellings of a path
// are caught), must not be a symbolic link (kinmocap replaces files by rename,
// which would replace the link itself: name the link's target instead), and, if
// it exists, must be a regular file — never a device, FIFO, socket or folder.
// An output *folder* may be a symbolic link to a folder.
//
// Example:
//   KINMOCAP_RETURN_IF_ERROR(CheckOutputPath(out_dir / "fused.jsonl", inputs));   // before the work
//   ... compute ...
//   KINMOCAP_ASSIGN_OR_RETURN(OutputSet outputs, OutputSet::Begin(out_dir, inputs));
//   KINMOCAP_RETURN_IF_ERROR(WriteFusedStream(outputs.Staged("fused.jsonl"), fused));
//   KINMOCAP_RETURN_IF_ERROR(outputs.Commit());   // destroyed uncommitted: nothing changes
#pragma once

#include "kinmocap/util/status.h"

#include <filesystem>
#include <functional>
#include <string>
#include <vector>

namespace kinmocap {

inline constexpr char kStagingFolderPrefix[] = ".kinmocap-staging-";
inline constexpr char kJournalName[] = ".kinmocap-journal";
inline constexpr char kLockName[] = ".kinmocap.lock";

// kInvalidArgument when `output` may not be written (see the rules above), naming the path and why, e.g.
// "output 'd0.kmbs' is the input 'streams/d0.kmbs': kinmocap never writes over its inputs".
// `inputs` may name folders: every regular file directly inside one counts as an input.
Status CheckOutputPath(const std::filesystem::path& output, const std::vector<std::filesystem::path>& inputs);

// Fails (kFailedPrecondition) when `path` is the target of an interrupted commit in its folder (its
// replacement is still staged), so a reader never mixes old and new outputs.
Status CheckNotPartOfInterruptedWrite(const std::filesystem::path& path);

// Blocks SIGINT, SIGTERM and SIGHUP in the calling thread (and the threads it starts later) and handles
// them on a thread of their own: staging folders and temporary files of this process are removed, then
// the process ends with the signal's default action (exit status 128 + signal). Also ignores SIGXFSZ, so a
// file-size limit (ulimit -f) makes a write fail with an error instead of killing the process. Call once,
// first thing in main().
void InstallCleanupOnSignals();

// While a handler is set, those signals call it (on the signal thread) instead of ending the process: a
// server (`kinmocap view`) stops cleanly on Ctrl-C. Set an empty function to restore the default.
void SetSignalStopHandler(std::function<void(int)> handler);

// Paths removed (recursively) by the signal handler while registered; used by OutputSet and
// AtomicFileWriter. Returns a handle for UnregisterCleanupPath; -1 when the registry is full.
int RegisterCleanupPath(const std::filesystem::path& path);
void UnregisterCleanupPath(int handle);

// An error message as a user should read it: staging folders and temporary names are implementation
// details, so "cannot write 'out/.kinmocap-staging-12-0/fused.jsonl': writing 'out/.kinmocap-staging-12-0/
// fused.jsonl.kinmocap-tmp-12-1': File too large" becomes "cannot write 'out/fused.jsonl': File too large".
std::string UserFacingMessage(std::string message);

struct OutputSetOptions {
  bool wait_for_lock = true;  // false: fail at once (kUnavailable) when another run holds the folder
};

class OutputSet {
 public:
  // Creates `folder` (and parents) if missing, locks it, completes an interrupted commit of an earlier
  // run, removes staging folders of killed runs, and creates this run's staging folder. `inputs` are the
  // files (or folders) the command reads: no output may be one of them.
  static StatusOr<OutputSet> Begin(const std::filesystem::path& folder,
                                   const std::vector<std::filesystem::path>& inputs,
                                   const OutputSetOptions& options = OutputSetOptions());

  OutputSet(OutputSet&& other) noexcept;
  OutputSet& operator=(OutputSet&& other) noexcept;
  OutputSet(const OutputSet&) = delete;
  OutputSet& operator=(const OutputSet&) = delete;
  ~OutputSet();  // uncommitted: removes the staging folder (and `folder` if Begin created it and it is empty)

  const std::filesystem::path& folder() const { return folder_; }

  // Where to write the output that will live at folder()/relative; its parent folders inside the staging
  // folder are created. `relative` must stay inside the folder (no "..", not absolute).
  std::filesystem::path Staged(const std::filesystem::path& relative);

  // Removes folder()/relative at Commit (a file the command owns that this run does not write again).
  void RemoveAtCommit(const std::filesystem::path& relative);

  // The final paths of every staged file, in folder order (for the command's "wrote:" list).
  StatusOr<std::vector<std::filesystem::path>> StagedOutputs() const;

  // Checks every staged file's final path (CheckOutputPath), then moves them all into place as described
  // above and releases the folder. After an error nothing was replaced (the old outputs stand).
  Status Commit();

 private:
  OutputSet() = default;
  void Release();

  std::filesystem::path folder_;
  std::filesystem::path staging_;
  std::vector<std::filesystem::path> inputs_;
  std::vector<std::filesystem::path> removals_;
  int lock_fd_ = -1;
  int lock_handle_ = -1;     // RegisterCleanupPath of the lock file
  int staging_handle_ = -1;  // RegisterCleanupPath of the staging folder
  bool created_folder_ = false;
  bool committed_ = false;
};

}  // namespace kinmocap
