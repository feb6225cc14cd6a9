#include "kinmocap/io/image_folder.h"

#include "kinmocap/sync/timestamp_matcher.h"
#include "kinmocap/util/check.h"

#include <algorithm>
#include <cctype>
#include <cmath>
#include <map>
#include <memory>
#include <numeric>
#include <opencv2/imgcodecs.hpp>
#include <set>
#include <system_error>
#include <utility>

namespace kinmocap {
namespace {

namespace fs = std::filesystem;

std::string Quote(const fs::path& path) { return "'" + path.string() + "'"; }

std::string Lower(std::string text) {
  for (char& c : text) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return text;
}

bool IsImageFile(const fs::path& path) {
  static const std::set<std::string> kExtensions = {
      ".png", ".jpg", ".jpeg", ".bmp", ".tif", ".tiff", ".pgm", ".ppm"};
  return kExtensions.count(Lower(path.extension().string())) > 0;
}

// The last run of digits in a stem, as a number (nullopt if none).
std::optional<double> TrailingNumber(const std::string& stem) {
  int end = static_cast<int>(stem.size()) - 1;
  while (end >= 0 && !std::isdigit(static_cast<unsigned char>(stem[end]))) --end;
  if (end < 0) return std::nullopt;
  int start = end;
  while (start > 0 && std::isdigit(static_cast<unsigned char>(stem[start - 1]))) --start;
  double value = 0.0;
  for (int i = start; i <= end; ++i) value = value * 10.0 + (stem[i] - '0');
  return value;
}

// "frame2" < "frame10": digit runs compare by value.
bool NaturalLess(const std::string& a, const std::string& b) {
  std::size_t i = 0, j = 0;
  while (i < a.size() && j < b.size()) {
    if (std::isdigit(static_cast<unsigned char>(a[i])) && std::isdigit(static_cast<unsigned char>(b[j]))) {
      std::size_t i2 = i, j2 = j;
      while (i2 < a.size() && std::isdigit(static_cast<unsigned char>(a[i2]))) ++i2;
      while (j2 < b.size() && std::isdigit(static_cast<unsigned char>(b[j2]))) ++j2;
      std::string da = a.substr(i, i2 - i), db = b.substr(j, j2 - j);
      da.erase(0, std::min(da.find_first_not_of('0'), da.size()));
      db.erase(0, std::min(db.find_first_not_of('0'), db.size()));
      if (da.size() != db.size()) return da.size() < db.size();
      if (da != db) return da < db;
      i = i2;
      j = j2;
    } else {
      if (a[i] != b[j]) return a[i] < b[j];
      ++i;
      ++j;
    }
  }
  return a.size() - i < b.size() - j;
}

struct FolderListing {
  std::map<std::string, fs::path> by_stem;  // stem -> file
};

StatusOr<FolderListing> ListFolder(const fs::path& folder) {
  std::error_code error;
  if (!fs::exists(folder, error)) return NotFoundError("image folder " + Quote(folder) + " does not exist");
  if (!fs::is_directory(folder, error)) return InvalidArgumentError(Quote(folder) + " is not a folder");
  FolderListing listing;
  fs::directory_iterator it(folder, error);
  if (error) return UnavailableError("cannot list image folder " + Quote(folder) + ": " + error.message());
  for (const fs::directory_entry& entry : it) {
    if (!entry.is_regular_file(error) || !IsImageFile(entry.path())) continue;
    const std::string stem = entry.path().stem().string();
    const auto [existing, inserted] = listing.by_stem.emplace(stem, entry.path());
    if (!inserted) {
      return InvalidArgumentError("image folder " + Quote(folder) + " has two images named '" + stem +
                                  "': " + Quote(existing->second.filename()) + " and " +
                                  Quote(entry.path().filename()));
    }
  }
  if (listing.by_stem.empty()) {
    return NotFoundError("no images (.png, .jpg, .jpeg, .bmp, .tif, .tiff, .pgm, .ppm) in " + Quote(folder));
  }
  return listing;
}

}  // namespace

void ImageFolderOptions::Check() const {
  THROW_CHECK(timestamp_unit_us > 0.0, "timestamp_unit_us must be positive");
  THROW_CHECK(max_timestamp_difference >= 0.0, "max_timestamp_difference must be >= 0");
}

StatusOr<ImageFolderSet> ScanImageFolders(const std::vector<fs::path>& folders,
                                          const ImageFolderOptions& options) {
  options.Check();
  if (folders.empty()) return InvalidArgumentError("no image folders given");
  std::vector<FolderListing> listings;
  for (std::size_t f = 0; f < folders.size(); ++f) {
    for (std::size_t g = 0; g < f; ++g) {
      std::error_code error;
      if (folders[f] == folders[g] || fs::equivalent(folders[f], folders[g], error)) {
        return InvalidArgumentError("image folder " + Quote(folders[f]) + " is given twice");
      }
    }
    KINMOCAP_ASSIGN_OR_RETURN(FolderListing listing, ListFolder(folders[f]));
    listings.push_back(std::move(listing));
  }
  ImageFolderSet set;
  set.folders = folders;
  const int num_folders = static_cast<int>(folders.size());
  for (const FolderListing& listing : listings)
    set.images_per_folder.push_back(static_cast<int>(listing.by_stem.size()));

  ImageMatching matching = options.matching;
  if (matching == ImageMatching::kAuto) {
    bool same_names = true;
    for (const FolderListing& listing : listings) {
      if (listing.by_stem.size() != listings[0].by_stem.size()) same_names = false;
      for (const auto& [stem, path] : listing.by_stem) {
        if (same_names && listings[0].by_stem.count(stem) == 0) same_names = false;
      }
    }
    bool all_digits = true;
    std::string example;
    for (const FolderListing& listing : listings) {
      for (const auto& [stem, path] : listing.by_stem) {
        if (all_digits && !TrailingNumber(stem)) {
          all_digits = false;
          example = path.string();
        }
      }
    }
    if (same_names) {
      matching = ImageMatching::kName;
    } else if (all_digits) {
      matching = ImageMatching::kTimestamp;
    } else {
      return InvalidArgumentError(
          "cannot match the image folders: their file names differ and '" + example +
          "' has no number to use as a timestamp (use the same names in every folder, or "
          "names ending in a timestamp)");
    }
  }
  set.matching = matching;

  if (matching == ImageMatching::kName) {
    std::set<std::string> stems;
    for (const FolderListing& listing : listings) {
      for (const auto& [stem, path] : listing.by_stem) stems.insert(stem);
    }
    std::vector<std::string> ordered(stems.begin(), stems.end());
    std::sort(ordered.begin(), ordered.end(), NaturalLess);
    for (const std::string& stem : ordered) {
      ImageFolderView view;
      view.name = stem;
      for (const FolderListing& listing : listings) {
        const auto it = listing.by_stem.find(stem);
        view.paths.push_back(it == listing.by_stem.end() ? std::nullopt
                                                         : std::optional<fs::path>(it->second));
      }
      set.views.push_back(std::move(view));
    }
  } else {
    // Timestamps per folder, sorted.
    std::vector<std::vector<std::pair<double, fs::path>>> stamps(num_folders);
    for (int f = 0; f < num_folders; ++f) {
      for (const auto& [stem, path] : listings[f].by_stem) {
        const std::optional<double> t = TrailingNumber(stem);
        if (!t) {
          return InvalidArgumentError(
              "image " + Quote(path) +
              ": the file name has no number to use as a timestamp (timestamp matching)");
        }
        stamps[f].emplace_back(*t, path);
      }
      std::sort(stamps[f].begin(), stamps[f].end());
      for (std::size_t i = 1; i < stamps[f].size(); ++i) {
        if (stamps[f][i].first == stamps[f][i - 1].first) {
          return InvalidArgumentError("image folder " + Quote(folders[f]) + ": " +
                                      Quote(stamps[f][i - 1].second.filename()) + " and " +
                                      Quote(stamps[f][i].second.filename()) + " have the same timestamp");
        }
      }
    }
    double tolerance = options.max_timestamp_difference;
    if (tolerance == 0.0) {
      double smallest_spacing = 0.0;
      for (const auto& list : stamps) {
        if (list.size() < 2) continue;
        std::vector<double> gaps;
        for (std::size_t i = 1; i < list.size(); ++i) gaps.push_back(list[i].first - list[i - 1].first);
        std::nth_element(
            gaps.begin(), gaps.begin() + static_cast<std::ptrdiff_t>(gaps.size() / 2), gaps.end());
        const double median = gaps[gaps.size() / 2];
        if (smallest_spacing == 0.0 || median < smallest_spacing) smallest_spacing = median;
      }
      tolerance = 0.25 * smallest_spacing;
    }
    // Greedy union: folder by folder, attach each image to the nearest view within the tolerance
    // that has no image of this folder yet (sync/timestamp_matcher.h; views in creation order, a tie
    // to the older view), else open a new view.
    std::vector<double> references;  // per view: the timestamp of its first image
    std::vector<ImageFolderView> views;
    for (int f = 0; f < num_folders; ++f) {
      for (const auto& [t, path] : stamps[f]) {
        std::optional<std::size_t> best =
            NearestTimestamp(references, t, tolerance, TimestampTie::kFirst, [&](std::size_t v) {
              return !views[v].paths[f];
            });
        if (!best) {
          ImageFolderView& view = views.emplace_back();
          view.name = path.stem().string();
          view.timestamp = std::chrono::microseconds(std::llround(t * options.timestamp_unit_us));
          view.paths.assign(num_folders, std::nullopt);
          references.push_back(t);
          best = views.size() - 1;
        }
        views[*best].paths[f] = path;
      }
    }
    std::vector<std::size_t> order(views.size());
    std::iota(order.begin(), order.end(), std::size_t{0});
    std::stable_sort(order.begin(), order.end(), [&](std::size_t a, std::size_t b) {
      return references[a] < references[b];
    });
    for (const std::size_t v : order) set.views.push_back(std::move(views[v]));
  }
  set.views_missing_per_folder.assign(num_folders, 0);
  for (const ImageFolderView& view : set.views) {
    for (int f = 0; f < num_folders; ++f) {
      if (!view.paths[f]) ++set.views_missing_per_folder[f];
    }
  }
  return set;
}

StatusOr<cv::Mat> ReadImage(const fs::path& path, std::optional<ImageSize> expected_size, bool grey) {
  std::error_code error;
  if (!fs::exists(path, error)) return NotFoundError("image " + Quote(path) + " does not exist");
  cv::Mat image;
  try {
    image = cv::imread(path.string(), grey ? cv::IMREAD_GRAYSCALE : cv::IMREAD_COLOR);
  } catch (const cv::Exception& e) {
    return DataLossError("cannot decode image " + Quote(path) + ": " + e.what());
  }
  if (image.empty())
    return DataLossError("cannot decode image " + Quote(path) + " (unreadable, corrupt or not an image)");
  if (expected_size && (image.cols != expected_size->width || image.rows != expected_size->height)) {
    return InvalidArgumentError("image " + Quote(path) + " is " + std::to_string(image.cols) + "x" +
                                std::to_string(image.rows) + " but " + std::to_string(expected_size->width) +
                                "x" + std::to_string(expected_size->height) + " is expected");
  }
  return image;
}

ViewImageLoader MakeImageFolderLoader(ImageFolderSet set) {
  auto shared = std::make_shared<const ImageFolderSet>(std::move(set));
  return [shared](int view, int device) -> StatusOr<ViewImage> {
    if (view < 0 || view >= static_cast<int>(shared->views.size()) || device < 0 ||
        device >= static_cast<int>(shared->folders.size())) {
      return OutOfRangeError("no view " + std::to_string(view) + " of device " + std::to_string(device) +
                             " in the image folders");
    }
    const std::optional<fs::path>& path = shared->views[view].paths[device];
    if (!path) return ViewImage{cv::Mat(), ""};
    KINMOCAP_ASSIGN_OR_RETURN(cv::Mat image, ReadImage(*path));
    return ViewImage{std::move(image), path->string()};
  };
}

}  // namespace kinmocap
