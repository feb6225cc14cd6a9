// File: image_folder.h
// -----------------------------------------------------------------------------
// Folders of still images, one folder per device (master first), matched into
// synchronized views — the `kinmocap calibrate --images DIR...` input of the
// target calibration (calib/target_calibration.h). docs/formats.md, "Calibration boards and image folders".
//
// Matching (ImageMatching):
// - kName: the same file stem in every folder ("0007.png" with "0007.jpg").
// - kTimestamp: the last run of digits in each stem is a timestamp in `timestamp_unit_us`
//   ("color_1000160.png", "1585000123456789.jpg" with timestamp_unit_us = 0.001 for ns).
//   Images of different folders whose timestamps differ by at most the tolerance form one view
//   (nearest first, sync/timestamp_matcher.h); the default tolerance is a quarter of the smallest
//   median frame spacing of the folders, so per-device offsets such as the 160 µs subordinate delay
//   match.
// - kAuto: kName when every folder holds the same stems, else kTimestamp when every stem has
//   digits, else an error.
// A view may lack some devices (a dropped frame); views are sorted by timestamp (kTimestamp) or
// by stem (kName, numeric-aware). Image files: .png .jpg .jpeg .bmp .tif .tiff .pgm .ppm (any
// case); other files are ignored. Errors name the folder or file.
//
// Example:
//   KINMOCAP_ASSIGN_OR_RETURN(ImageFolderSet set, ScanImageFolders({"master", "sub1", "sub2"}));
//   ViewImageLoader load = MakeImageFolderLoader(set);
//   KINMOCAP_ASSIGN_OR_RETURN(auto table, DetectBoardsInViews(detector, cameras, set.views.size(), load));
#pragma once

#include "kinmocap/calib/target_calibration.h"
#include "kinmocap/camera/calibration.h"
#include "kinmocap/util/status.h"

#include <chrono>
#include <filesystem>
#include <opencv2/core.hpp>
#include <optional>
#include <string>
#include <vector>

namespace kinmocap {

enum class ImageMatching {
  kAuto,
  kName,
  kTimestamp,
};

struct ImageFolderOptions {
  ImageMatching matching = ImageMatching::kAuto;
  // kTimestamp: microseconds per unit of the numbers in file names (1 = µs, 1000 = ms,
  // 0.001 = ns; > 0).
  double timestamp_unit_us = 1.0;
  // kTimestamp: largest difference of matched timestamps, in file-name units (>= 0); 0 = auto
  // (a quarter of the smallest median spacing; exact matches only when no folder has two images).
  double max_timestamp_difference = 0.0;

  void Check() const;
};

struct ImageFolderView {
  std::string name;                                         // stem (kName) or the first image's stem
  std::optional<std::chrono::microseconds> timestamp;       // kTimestamp: the view's first timestamp
  std::vector<std::optional<std::filesystem::path>> paths;  // per folder; nullopt = no image
};

struct ImageFolderSet {
  std::vector<std::filesystem::path> folders;
  ImageMatching matching = ImageMatching::kName;  // the matching used (never kAuto)
  std::vector<ImageFolderView> views;
  std::vector<int> images_per_folder;
  std::vector<int> views_missing_per_folder;  // views without an image of that folder
};

// Lists and matches the folders (folders[0] = master). Errors: InvalidArgument (no folder, the
// same folder twice, a path that is not a folder, two files with one stem in a folder, a stem
// without digits for kTimestamp, kAuto that can match neither way), NotFound (a folder that does
// not exist or holds no image). Messages name the folder or file.
StatusOr<ImageFolderSet> ScanImageFolders(const std::vector<std::filesystem::path>& folders,
                                          const ImageFolderOptions& options = {});

// Reads one image as 8-bit grey (or BGR). Errors name the file: NotFound (missing), DataLoss
// ("cannot decode image 'x.png'"), InvalidArgument when `expected_size` is given and differs
// ("image 'sub1/0003.png' is 1920x1080 but 1280x720 is expected").
StatusOr<cv::Mat> ReadImage(const std::filesystem::path& path,
                            std::optional<ImageSize> expected_size = std::nullopt,
                            bool grey = true);

// A thread-safe loader over a scanned set for DetectBoardsInViews / CalibrateRigFromImages:
// (view, device) -> the grey image and its path as the source (an empty image where the view
// has no image of that device); read errors come back as the loader's status.
ViewImageLoader MakeImageFolderLoader(ImageFolderSet set);

}  // namespace kinmocap
