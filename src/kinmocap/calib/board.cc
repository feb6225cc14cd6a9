#include "kinmocap/calib/board.h"

#include "kinmocap/camera/projection.h"
#include "kinmocap/util/check.h"

#include <algorithm>
#include <array>
#include <charconv>
#include <cmath>
#include <cstdio>
#include <opencv2/aruco/charuco.hpp>
#include <opencv2/calib3d.hpp>
#include <opencv2/imgproc.hpp>
#include <utility>

namespace kinmocap {
namespace {

constexpr std::string_view kDefaultDictionary = "DICT_5X5_100";

struct DictionaryEntry {
  std::string_view name;
  cv::aruco::PREDEFINED_DICTIONARY_NAME id;
  int size;
};

constexpr std::array<DictionaryEntry, 21> kDictionaries = {{
    {"DICT_4X4_50", cv::aruco::DICT_4X4_50, 50},
    {"DICT_4X4_100", cv::aruco::DICT_4X4_100, 100},
    {"DICT_4X4_250", cv::aruco::DICT_4X4_250, 250},
    {"DICT_4X4_1000", cv::aruco::DICT_4X4_1000, 1000},
    {"DICT_5X5_50", cv::aruco::DICT_5X5_50, 50},
    {"DICT_5X5_100", cv::aruco::DICT_5X5_100, 100},
    {"DICT_5X5_250", cv::aruco::DICT_5X5_250, 250},
    {"DICT_5X5_1000", cv::aruco::DICT_5X5_1000, 1000},
    {"DICT_6X6_50", cv::aruco::DICT_6X6_50, 50},
    {"DICT_6X6_100", cv::aruco::DICT_6X6_100, 100},
    {"DICT_6X6_250", cv::aruco::DICT_6X6_250, 250},
    {"DICT_6X6_1000", cv::aruco::DICT_6X6_1000, 1000},
    {"DICT_7X7_50", cv::aruco::DICT_7X7_50, 50},
    {"DICT_7X7_100", cv::aruco::DICT_7X7_100, 100},
    {"DICT_7X7_250", cv::aruco::DICT_7X7_250, 250},
    {"DICT_7X7_1000", cv::aruco::DICT_7X7_1000, 1000},
    {"DICT_ARUCO_ORIGINAL", cv::aruco::DICT_ARUCO_ORIGINAL, 1024},
    {"DICT_APRILTAG_16h5", cv::aruco::DICT_APRILTAG_16h5, 30},
    {"DICT_APRILTAG_25h9", cv::aruco::DICT_APRILTAG_25h9, 35},
    {"DICT_APRILTAG_36h10", cv::aruco::DICT_APRILTAG_36h10, 2320},
    {"DICT_APRILTAG_36h11", cv::aruco::DICT_APRILTAG_36h11, 587},
}};

const DictionaryEntry* FindDictionary(std::string_view name) {
  for (const DictionaryEntry& entry : kDictionaries) {
    if (entry.name == name) return &entry;
  }
  return nullptr;
}

std::string FormatLength(double mm) {
  char buffer[64];
  std::snprintf(buffer, sizeof(buffer), "%.10g", mm);
  return std::string(buffer) + "mm";
}

std::vector<std::string_view> Split(std::string_view text, char separator) {
  std::vector<std::string_view> parts;
  std::size_t start = 0;
  while (true) {
    const std::size_t end = text.find(separator, start);
    if (end == std::string_view::npos) {
      parts.push_back(text.substr(start));
      return parts;
    }
    parts.push_back(text.substr(start, end - start));
    start = end + 1;
  }
}

std::string ToLower(std::string_view text) {
  std::string out(text);
  for (char& c : out) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return out;
}

std::optional<int> ParseInt(std::string_view text) {
  int value = 0;
  const auto result = std::from_chars(text.data(), text.data() + text.size(), value);
  if (result.ec != std::errc() || result.ptr != text.data() + text.size()) return std::nullopt;
  return value;
}

// "15mm", "1.5cm", "0.015m" -> mm.
StatusOr<double> ParseLength(std::string_view spec, std::string_view what, std::string_view text) {
  const std::string prefix =
      "board spec '" + std::string(spec) + "': " + std::string(what) + " '" + std::string(text) + "'";
  double value = 0.0;
  const auto result = std::from_chars(text.data(), text.data() + text.size(), value);
  if (result.ec != std::errc() || result.ptr == text.data()) {
    return InvalidArgumentError(prefix + ": expected a length such as 15mm");
  }
  const std::string unit = ToLower(std::string_view(result.ptr, text.data() + text.size() - result.ptr));
  double scale = 0.0;
  if (unit == "mm") {
    scale = 1.0;
  } else if (unit == "cm") {
    scale = 10.0;
  } else if (unit == "m") {
    scale = 1000.0;
  } else if (unit.empty()) {
    return InvalidArgumentError(prefix + ": give a unit (mm, cm or m), e.g. " + std::string(text) + "mm");
  } else {
    return InvalidArgumentError(prefix + ": unknown unit '" + unit + "' (use mm, cm or m)");
  }
  const double mm = value * scale;
  if (!(mm > 0.0) || !std::isfinite(mm)) return InvalidArgumentError(prefix + ": must be positive");
  return mm;
}

// "9x6" -> (9, 6).
StatusOr<std::pair<int, int>> ParseCounts(std::string_view spec,
                                          std::string_view what,
                                          std::string_view text) {
  const std::string lower = ToLower(text);
  const std::size_t x = lower.find('x');
  const std::string prefix =
      "board spec '" + std::string(spec) + "': " + std::string(what) + " '" + std::string(text) + "'";
  if (x == std::string::npos) return InvalidArgumentError(prefix + ": expected <columns>x<rows>, e.g. 9x6");
  const std::optional<int> columns = ParseInt(std::string_view(lower).substr(0, x));
  const std::optional<int> rows = ParseInt(std::string_view(lower).substr(x + 1));
  if (!columns || !rows) return InvalidArgumentError(prefix + ": expected <columns>x<rows>, e.g. 9x6");
  return std::make_pair(*columns, *rows);
}

cv::Mat ToGrey(const cv::Mat& image) {
  THROW_CHECK(!image.empty(), "empty image");
  THROW_CHECK_EQ(image.depth(), CV_8U, "board detection needs an 8-bit image");
  if (image.channels() == 1) return image;
  cv::Mat grey;
  if (image.channels() == 3) {
    cv::cvtColor(image, grey, cv::COLOR_BGR2GRAY);
  } else if (image.channels() == 4) {
    cv::cvtColor(image, grey, cv::COLOR_BGRA2GRAY);
  } else {
    THROW_CHECK(false, "board detection needs a grey, BGR or BGRA image");
  }
  return grey;
}

// Bilinear grey value at a pixel position (centre-of-pixel coordinates); nullopt outside.
std::optional<double> SampleGrey(const cv::Mat& grey, const cv::Point2d& p) {
  if (!(p.x >= 0.0 && p.y >= 0.0 && p.x <= grey.cols - 1.0 && p.y <= grey.rows - 1.0)) return std::nullopt;
  const int x0 = std::min(static_cast<int>(p.x), grey.cols - 2 < 0 ? 0 : grey.cols - 2);
  const int y0 = std::min(static_cast<int>(p.y), grey.rows - 2 < 0 ? 0 : grey.rows - 2);
  const int x1 = std::min(x0 + 1, grey.cols - 1);
  const int y1 = std::min(y0 + 1, grey.rows - 1);
  const double fx = p.x - x0;
  const double fy = p.y - y0;
  const double v00 = grey.at<std::uint8_t>(y0, x0);
  const double v10 = grey.at<std::uint8_t>(y0, x1);
  const double v01 = grey.at<std::uint8_t>(y1, x0);
  const double v11 = grey.at<std::uint8_t>(y1, x1);
  return (1 - fy) * ((1 - fx) * v00 + fx * v10) + fy * ((1 - fx) * v01 + fx * v11);
}

// Mean grey value of a board square given its four image corners (centre and four points
// half-way to the corners).
std::optional<double> SquareValue(const cv::Mat& grey, const std::array<cv::Point2d, 4>& corners) {
  const cv::Point2d centre = 0.25 * (corners[0] + corners[1] + corners[2] + corners[3]);
  double sum = 0.0;
  int count = 0;
  std::array<cv::Point2d, 5> samples = {centre,
                                        0.5 * (centre + corners[0]),
                                        0.5 * (centre + corners[1]),
                                        0.5 * (centre + corners[2]),
                                        0.5 * (centre + corners[3])};
  for (const cv::Point2d& p : samples) {
    const std::optional<double> v = SampleGrey(grey, p);
    if (!v) return std::nullopt;
    sum += *v;
    ++count;
  }
  return sum / count;
}

cv::Point2d ApplyHomography(const cv::Matx33d& h, double x, double y) {
  const cv::Vec3d p = h * cv::Vec3d(x, y, 1.0);
  return {p[0] / p[2], p[1] / p[2]};
}

// Chessboard corner search. kAuto: cv::findChessboardCorners with a global threshold (a few ms
// on evenly lit boards), then cv::findChessboardCornersSB (~0.2 s on 720P, copes with oblique and
// blurred boards; only when cv::checkChessboard sees a pattern), then findChessboardCorners with the adaptive
// threshold (~0.5-1 s) and, if asked, histogram equalization (can take seconds on flat, noisy backgrounds).
// kClassic: the findChessboardCorners stages only. CALIB_CB_FAST_CHECK makes those return quickly when no
// board is in view. Sets *needs_refinement when the corners still need cv::cornerSubPix.
bool FindChessboard(const cv::Mat& grey,
                    cv::Size pattern,
                    const BoardDetectorOptions& options,
                    std::vector<cv::Point2f>* corners,
                    bool* needs_refinement) {
  *needs_refinement = true;
  if (options.chessboard_detector == ChessboardDetectorKind::kSectorBased) {
    *needs_refinement = false;
    return cv::findChessboardCornersSB(
        grey, pattern, *corners, cv::CALIB_CB_EXHAUSTIVE | cv::CALIB_CB_ACCURACY);
  }
  if (cv::findChessboardCorners(grey, pattern, *corners, cv::CALIB_CB_FAST_CHECK)) return true;
  // The sector-based search has no quick rejection of its own: gate it with OpenCV's fast check.
  if (options.chessboard_detector == ChessboardDetectorKind::kAuto && cv::checkChessboard(grey, pattern) &&
      cv::findChessboardCornersSB(grey, pattern, *corners, 0)) {
    return true;
  }
  if (cv::findChessboardCorners(
          grey, pattern, *corners, cv::CALIB_CB_ADAPTIVE_THRESH | cv::CALIB_CB_FAST_CHECK)) {
    return true;
  }
  return options.normalize_image &&
         cv::findChessboardCorners(
             grey,
             pattern,
             *corners,
             cv::CALIB_CB_ADAPTIVE_THRESH | cv::CALIB_CB_NORMALIZE_IMAGE | cv::CALIB_CB_FAST_CHECK);
}

int AutoHalfWindow(double spacing_px) {
  return std::clamp(static_cast<int>(std::floor(0.4 * spacing_px)), 2, 10);
}

}  // namespace

std::string_view BoardTypeName(BoardType type) {
  switch (type) {
    case BoardType::kChessboard:
      return "chessboard";
    case BoardType::kCharuco:
      return "charuco";
  }
  return "unknown";
}

// ---------------------------------------------------------------------------------------------
// BoardSpec

void BoardSpec::Check() const {
  THROW_CHECK_GE(columns, 3, "a board needs at least 3 columns");
  THROW_CHECK_GE(rows, 3, "a board needs at least 3 rows");
  THROW_CHECK_LE(columns, 100, "more than 100 columns");
  THROW_CHECK_LE(rows, 100, "more than 100 rows");
  THROW_CHECK(square_mm > 0.0 && std::isfinite(square_mm), "square size must be positive");
  if (type == BoardType::kChessboard) {
    THROW_CHECK_NE(columns, rows, "a square chessboard (W == H) has no defined orientation; use W != H");
    THROW_CHECK_EQ(marker_mm, 0.0, "chessboards have no markers");
  } else {
    THROW_CHECK(marker_mm > 0.0 && marker_mm < square_mm, "ChArUco marker size must be in (0, square size)");
    const DictionaryEntry* entry = FindDictionary(dictionary);
    THROW_CHECK(entry != nullptr, "unknown ArUco dictionary '" + dictionary + "'");
    THROW_CHECK_LE(NumMarkers(), entry->size, "the dictionary has too few markers for this board");
  }
}

int BoardSpec::CornerColumns() const { return type == BoardType::kChessboard ? columns : columns - 1; }
int BoardSpec::CornerRows() const { return type == BoardType::kChessboard ? rows : rows - 1; }
int BoardSpec::NumCorners() const { return CornerColumns() * CornerRows(); }
int BoardSpec::NumMarkers() const { return type == BoardType::kCharuco ? (columns * rows) / 2 : 0; }

std::vector<Eigen::Vector3d> BoardSpec::CornerPositions() const {
  std::vector<Eigen::Vector3d> positions;
  positions.reserve(NumCorners());
  const double offset = type == BoardType::kChessboard ? 0.0 : square_mm;
  for (int row = 0; row < CornerRows(); ++row) {
    for (int col = 0; col < CornerColumns(); ++col) {
      positions.emplace_back(offset + col * square_mm, offset + row * square_mm, 0.0);
    }
  }
  return positions;
}

bool BoardSpec::IsSymmetric() const { return type == BoardType::kChessboard && (columns + rows) % 2 == 0; }

int BoardSpec::RotatedCornerId(int id) const {
  THROW_CHECK(type == BoardType::kChessboard, "only chessboard labelings can be turned");
  THROW_CHECK(id >= 0 && id < NumCorners(), "corner id out of range");
  return NumCorners() - 1 - id;
}

Rigid3d BoardSpec::BoardFromTurnedBoard() const {
  if (type != BoardType::kChessboard) return Rigid3d::Identity();
  // (x, y) -> ((W - 1) s - x, (H - 1) s - y): a 180° turn about z plus the shift.
  return Rigid3d(Eigen::Quaterniond(Eigen::AngleAxisd(M_PI, Eigen::Vector3d::UnitZ())),
                 Eigen::Vector3d((columns - 1) * square_mm, (rows - 1) * square_mm, 0.0));
}

Eigen::Vector2d BoardSpec::PatternMin() const {
  return type == BoardType::kChessboard ? Eigen::Vector2d(-square_mm, -square_mm) : Eigen::Vector2d::Zero();
}

Eigen::Vector2d BoardSpec::PatternMax() const {
  return Eigen::Vector2d(columns * square_mm, rows * square_mm);
}

std::string BoardSpec::ToString() const {
  std::string out = std::string(BoardTypeName(type)) + ":" + std::to_string(columns) + "x" +
                    std::to_string(rows) + ":" + FormatLength(square_mm);
  if (type == BoardType::kCharuco) out += ":" + FormatLength(marker_mm) + ":" + dictionary;
  return out;
}

std::vector<std::string> ArucoDictionaryNames() {
  std::vector<std::string> names;
  for (const DictionaryEntry& entry : kDictionaries) names.emplace_back(entry.name);
  return names;
}

std::optional<int> ArucoDictionarySize(std::string_view name) {
  const DictionaryEntry* entry = FindDictionary(name);
  if (entry == nullptr) return std::nullopt;
  return entry->size;
}

StatusOr<BoardSpec> ParseBoardSpec(std::string_view text) {
  const std::string quoted = "board spec '" + std::string(text) + "'";
  const std::vector<std::string_view> parts = Split(text, ':');
  const std::string type = ToLower(parts[0]);
  BoardSpec spec;
  if (type == "chessboard" || type == "checkerboard") {
    const std::string usage =
        " (expected chessboard:<W>x<H>:<square>, W x H inner corners, e.g. chessboard:9x6:15mm)";
    if (parts.size() < 2) return InvalidArgumentError(quoted + ": missing the corner counts" + usage);
    if (parts.size() < 3) return InvalidArgumentError(quoted + ": missing the square size" + usage);
    if (parts.size() > 3) return InvalidArgumentError(quoted + ": too many fields" + usage);
    spec.type = BoardType::kChessboard;
    KINMOCAP_ASSIGN_OR_RETURN(const auto counts, ParseCounts(text, "inner corners", parts[1]));
    spec.columns = counts.first;
    spec.rows = counts.second;
    KINMOCAP_ASSIGN_OR_RETURN(spec.square_mm, ParseLength(text, "square size", parts[2]));
    if (spec.columns < 3 || spec.rows < 3 || spec.columns > 100 || spec.rows > 100) {
      return InvalidArgumentError(quoted + ": inner corners '" + std::string(parts[1]) +
                                  "' must be 3..100 each (a board of 10x7 squares has 9x6 inner corners)");
    }
    if (spec.columns == spec.rows) {
      return InvalidArgumentError(
          quoted + ": inner corners '" + std::string(parts[1]) +
          "': a square chessboard has no defined orientation; use a board with W != H");
    }
    return spec;
  }
  if (type == "charuco") {
    const std::string usage =
        " (expected charuco:<X>x<Y>:<square>:<marker>[:<dictionary>], X x Y squares, e.g. "
        "charuco:5x7:40mm:30mm:DICT_5X5_100)";
    if (parts.size() < 2) return InvalidArgumentError(quoted + ": missing the square counts" + usage);
    if (parts.size() < 3) return InvalidArgumentError(quoted + ": missing the square size" + usage);
    if (parts.size() < 4) return InvalidArgumentError(quoted + ": missing the marker size" + usage);
    if (parts.size() > 5) return InvalidArgumentError(quoted + ": too many fields" + usage);
    spec.type = BoardType::kCharuco;
    KINMOCAP_ASSIGN_OR_RETURN(const auto counts, ParseCounts(text, "squares", parts[1]));
    spec.columns = counts.first;
    spec.rows = counts.second;
    if (spec.columns < 3 || spec.rows < 3 || spec.columns > 100 || spec.rows > 100) {
      return InvalidArgumentError(quoted + ": squares '" + std::string(parts[1]) + "' must be 3..100 each");
    }
    KINMOCAP_ASSIGN_OR_RETURN(spec.square_mm, ParseLength(text, "square size", parts[2]));
    KINMOCAP_ASSIGN_OR_RETURN(spec.marker_mm, ParseLength(text, "marker size", parts[3]));
    if (spec.marker_mm >= spec.square_mm) {
      return InvalidArgumentError(quoted + ": marker size '" + std::string(parts[3]) +
                                  "' must be smaller than the square size '" + std::string(parts[2]) + "'");
    }
    spec.dictionary = parts.size() == 5 ? std::string(parts[4]) : std::string(kDefaultDictionary);
    const DictionaryEntry* entry = FindDictionary(spec.dictionary);
    if (entry == nullptr) {
      // Be lenient about case ("dict_5x5_100").
      for (const DictionaryEntry& candidate : kDictionaries) {
        if (ToLower(candidate.name) == ToLower(spec.dictionary)) entry = &candidate;
      }
      if (entry == nullptr) {
        return InvalidArgumentError(quoted + ": unknown dictionary '" + spec.dictionary +
                                    "' (use an OpenCV predefined name such as DICT_4X4_50, DICT_5X5_100, "
                                    "DICT_6X6_250 or DICT_APRILTAG_36h11)");
      }
      spec.dictionary = std::string(entry->name);
    }
    if (spec.NumMarkers() > entry->size) {
      return InvalidArgumentError(quoted + ": a " + std::string(parts[1]) + " board needs " +
                                  std::to_string(spec.NumMarkers()) + " markers but " + spec.dictionary +
                                  " has " + std::to_string(entry->size));
    }
    return spec;
  }
  return InvalidArgumentError(
      quoted + ": unknown board type '" + std::string(parts[0]) +
      "' (use chessboard:<W>x<H>:<square> or charuco:<X>x<Y>:<square>:<marker>[:<dictionary>])");
}

// ---------------------------------------------------------------------------------------------
// Detection

void BoardDetectorOptions::Check() const {
  THROW_CHECK_GE(subpixel_half_window_px, 0, "subpixel_half_window_px must be >= 0");
  THROW_CHECK_LE(subpixel_half_window_px, 50, "subpixel_half_window_px must be <= 50");
  THROW_CHECK_GE(min_charuco_corners, 4, "min_charuco_corners must be >= 4");
  THROW_CHECK(charuco_min_markers == 1 || charuco_min_markers == 2, "charuco_min_markers must be 1 or 2");
}

struct BoardDetector::Impl {
  cv::Ptr<cv::aruco::Dictionary> dictionary;
  cv::Ptr<cv::aruco::CharucoBoard> charuco;
};

BoardDetector::BoardDetector(BoardSpec spec, BoardDetectorOptions options)
    : spec_(std::move(spec)), options_(options) {
  spec_.Check();
  options_.Check();
  auto impl = std::make_shared<Impl>();
  if (spec_.type == BoardType::kCharuco) {
    impl->dictionary = cv::aruco::getPredefinedDictionary(FindDictionary(spec_.dictionary)->id);
    impl->charuco = cv::aruco::CharucoBoard::create(spec_.columns,
                                                    spec_.rows,
                                                    static_cast<float>(spec_.square_mm),
                                                    static_cast<float>(spec_.marker_mm),
                                                    impl->dictionary);
  }
  impl_ = std::move(impl);
}

namespace {

struct CameraMatrices {
  cv::Mat camera_matrix;
  cv::Mat dist_coeffs;
};

std::optional<CameraMatrices> ToOpenCv(const CameraIntrinsics* intrinsics) {
  if (intrinsics == nullptr || !(intrinsics->fx > 0.0) || !(intrinsics->fy > 0.0)) return std::nullopt;
  CameraMatrices m;
  m.camera_matrix = (cv::Mat_<double>(3, 3) << intrinsics->fx,
                     0,
                     intrinsics->cx,
                     0,
                     intrinsics->fy,
                     intrinsics->cy,
                     0,
                     0,
                     1);
  const std::array<double, 8> d = intrinsics->OpenCvDistortion();
  m.dist_coeffs = cv::Mat(1, 8, CV_64F);
  for (int i = 0; i < 8; ++i) m.dist_coeffs.at<double>(0, i) = d[i];
  return m;
}

// Orders the W x H grid so that board x, board y and the image have the board's handedness and
// (for W + H odd) the even inner squares are the dark ones.
void OrientChessboard(const BoardSpec& spec,
                      const cv::Mat& grey,
                      std::vector<cv::Point2f>* corners,
                      BoardDetection* detection) {
  const int w = spec.columns;
  const int h = spec.rows;
  auto at = [&](int col, int row) -> cv::Point2d { return (*corners)[row * w + col]; };
  // Handedness: in image coordinates (y down) the board's x × y must be positive.
  const cv::Point2d along_x = at(w - 1, 0) - at(0, 0);
  const cv::Point2d along_y = at(0, h - 1) - at(0, 0);
  if (along_x.x * along_y.y - along_x.y * along_y.x < 0.0) {
    for (int row = 0; row < h; ++row) {
      std::reverse(corners->begin() + row * w, corners->begin() + (row + 1) * w);
    }
  }
  if (spec.IsSymmetric()) {
    detection->orientation_ambiguous = true;
    return;
  }
  double even_sum = 0.0, odd_sum = 0.0;
  int even_count = 0, odd_count = 0;
  for (int row = 0; row + 1 < h; ++row) {
    for (int col = 0; col + 1 < w; ++col) {
      const std::optional<double> v =
          SquareValue(grey, {at(col, row), at(col + 1, row), at(col + 1, row + 1), at(col, row + 1)});
      if (!v) continue;
      if ((row + col) % 2 == 0) {
        even_sum += *v;
        ++even_count;
      } else {
        odd_sum += *v;
        ++odd_count;
      }
    }
  }
  if (even_count == 0 || odd_count == 0) return;
  if (even_sum / even_count > odd_sum / odd_count) {
    // The even squares are light: this is the labeling of the board turned by 180°.
    std::reverse(corners->begin(), corners->end());
  }
}

// True if the checker pattern continues (in phase) one square beyond the board's outer squares on
// some side, i.e. the printed board has more inner corners than the spec.
bool ChessboardExtendsBeyondSpec(const BoardSpec& spec,
                                 const cv::Mat& grey,
                                 const std::vector<cv::Point2f>& corners) {
  const int w = spec.columns;
  const int h = spec.rows;
  const double s = spec.square_mm;
  std::vector<cv::Point2f> board_points;
  board_points.reserve(corners.size());
  for (int row = 0; row < h; ++row) {
    for (int col = 0; col < w; ++col)
      board_points.emplace_back(static_cast<float>(col * s), static_cast<float>(row * s));
  }
  const cv::Mat hm = cv::findHomography(board_points, corners, 0);
  if (hm.empty()) return false;
  const cv::Matx33d homography(hm);
  auto square_value = [&](int a, int b) -> std::optional<double> {
    // Square with index (a, b): spans [(a - 1) s, a s] x [(b - 1) s, b s]; (0, 0) is the black
    // corner square.
    const double x0 = (a - 1) * s, y0 = (b - 1) * s;
    return SquareValue(grey,
                       {ApplyHomography(homography, x0, y0),
                        ApplyHomography(homography, x0 + s, y0),
                        ApplyHomography(homography, x0 + s, y0 + s),
                        ApplyHomography(homography, x0, y0 + s)});
  };
  // Contrast of the detected squares.
  double black = 0.0, white = 0.0;
  int black_count = 0, white_count = 0;
  for (int b = 1; b < h; ++b) {
    for (int a = 1; a < w; ++a) {
      const std::optional<double> v = square_value(a, b);
      if (!v) continue;
      if ((a + b) % 2 == 0) {
        black += *v;
        ++black_count;
      } else {
        white += *v;
        ++white_count;
      }
    }
  }
  if (black_count == 0 || white_count == 0) return false;
  const double contrast = white / white_count - black / black_count;
  if (!(contrast > 10.0)) return false;
  // The four rows of squares just outside the board's own outer squares.
  std::array<std::vector<std::pair<int, int>>, 4> sides;
  for (int a = 0; a <= w; ++a) {
    sides[0].emplace_back(a, -1);
    sides[1].emplace_back(a, h + 1);
  }
  for (int b = 0; b <= h; ++b) {
    sides[2].emplace_back(-1, b);
    sides[3].emplace_back(w + 1, b);
  }
  for (const auto& side : sides) {
    std::vector<std::pair<double, double>> values;  // (value, expected sign: +1 white, -1 black)
    for (const auto& [a, b] : side) {
      const std::optional<double> v = square_value(a, b);
      if (v) values.emplace_back(*v, ((a + b) % 2 + 2) % 2 == 0 ? -1.0 : 1.0);
    }
    if (values.size() < 3) continue;
    double mean = 0.0;
    for (const auto& [v, sign] : values) mean += v;
    mean /= static_cast<double>(values.size());
    double score = 0.0;
    for (const auto& [v, sign] : values) score += sign * (v - mean);
    score /= static_cast<double>(values.size()) * 0.5 * contrast;
    if (score > 0.5) return true;
  }
  return false;
}

void DetectChessboard(const BoardSpec& spec,
                      const BoardDetectorOptions& options,
                      const cv::Mat& grey,
                      BoardDetection* detection) {
  const cv::Size pattern(spec.columns, spec.rows);
  std::vector<cv::Point2f> corners;
  bool needs_refinement = true;
  const bool found = FindChessboard(grey, pattern, options, &corners, &needs_refinement);
  if (!found || static_cast<int>(corners.size()) != spec.NumCorners()) {
    detection->message = "no " + std::to_string(spec.columns) + "x" + std::to_string(spec.rows) +
                         " chessboard (inner corners) found";
    return;
  }
  if (needs_refinement) {
    double min_spacing = 1e9;
    for (int row = 0; row < spec.rows; ++row) {
      for (int col = 0; col < spec.columns; ++col) {
        const cv::Point2f& p = corners[row * spec.columns + col];
        if (col + 1 < spec.columns)
          min_spacing = std::min<double>(min_spacing, cv::norm(corners[row * spec.columns + col + 1] - p));
        if (row + 1 < spec.rows)
          min_spacing = std::min<double>(min_spacing, cv::norm(corners[(row + 1) * spec.columns + col] - p));
      }
    }
    const int half =
        options.subpixel_half_window_px > 0 ? options.subpixel_half_window_px : AutoHalfWindow(min_spacing);
    cv::cornerSubPix(grey,
                     corners,
                     cv::Size(half, half),
                     cv::Size(-1, -1),
                     cv::TermCriteria(cv::TermCriteria::COUNT | cv::TermCriteria::EPS, 50, 1e-3));
  }
  OrientChessboard(spec, grey, &corners, detection);
  if (options.check_board_extent)
    detection->board_larger_than_spec = ChessboardExtendsBeyondSpec(spec, grey, corners);
  detection->found = true;
  detection->corner_ids.resize(corners.size());
  detection->corners_px.resize(corners.size());
  for (std::size_t i = 0; i < corners.size(); ++i) {
    detection->corner_ids[i] = static_cast<int>(i);
    detection->corners_px[i] = Eigen::Vector2d(corners[i].x, corners[i].y);
  }
}

void DetectCharuco(const BoardSpec& spec,
                   const BoardDetectorOptions& options,
                   const cv::Mat& grey,
                   const cv::Ptr<cv::aruco::Dictionary>& dictionary,
                   const cv::Ptr<cv::aruco::CharucoBoard>& board,
                   const CameraIntrinsics* intrinsics,
                   BoardDetection* detection) {
  cv::Ptr<cv::aruco::DetectorParameters> parameters = cv::aruco::DetectorParameters::create();
  parameters->cornerRefinementMethod = cv::aruco::CORNER_REFINE_NONE;
  std::vector<std::vector<cv::Point2f>> marker_corners, rejected;
  std::vector<int> marker_ids;
  cv::aruco::detectMarkers(grey, dictionary, marker_corners, marker_ids, parameters, rejected);
  // Markers of the dictionary that are not on this board hint at a wrong spec; drop them.
  std::vector<std::vector<cv::Point2f>> kept_corners;
  std::vector<int> kept_ids;
  for (std::size_t i = 0; i < marker_ids.size(); ++i) {
    if (marker_ids[i] >= 0 && marker_ids[i] < spec.NumMarkers()) {
      kept_corners.push_back(marker_corners[i]);
      kept_ids.push_back(marker_ids[i]);
    } else {
      ++detection->unknown_marker_ids;
    }
  }
  const std::optional<CameraMatrices> camera = ToOpenCv(intrinsics);
  if (options.refine_charuco_markers && !kept_ids.empty()) {
    if (camera) {
      cv::aruco::refineDetectedMarkers(
          grey, board, kept_corners, kept_ids, rejected, camera->camera_matrix, camera->dist_coeffs);
    } else {
      cv::aruco::refineDetectedMarkers(grey, board, kept_corners, kept_ids, rejected);
    }
  }
  detection->markers_detected = static_cast<int>(kept_ids.size());
  if (kept_ids.empty()) {
    detection->message =
        "no " + spec.dictionary + " marker of the board found" +
        (detection->unknown_marker_ids > 0
             ? " (" + std::to_string(detection->unknown_marker_ids) + " markers with ids not on a " +
                   std::to_string(spec.columns) + "x" + std::to_string(spec.rows) + " board)"
             : "");
    return;
  }
  std::vector<cv::Point2f> charuco_corners;
  std::vector<int> charuco_ids;
  // With the camera model the corners are interpolated through it; without, by the markers' homography.
  const cv::_InputArray camera_matrix = camera ? cv::_InputArray(camera->camera_matrix) : cv::_InputArray();
  const cv::_InputArray dist_coeffs = camera ? cv::_InputArray(camera->dist_coeffs) : cv::_InputArray();
  cv::aruco::interpolateCornersCharuco(kept_corners,
                                       kept_ids,
                                       grey,
                                       board,
                                       charuco_corners,
                                       charuco_ids,
                                       camera_matrix,
                                       dist_coeffs,
                                       options.charuco_min_markers);
  if (static_cast<int>(charuco_ids.size()) < options.min_charuco_corners) {
    detection->message = "only " + std::to_string(charuco_ids.size()) + " ChArUco corners (need " +
                         std::to_string(options.min_charuco_corners) + ")";
    return;
  }
  if (cv::aruco::testCharucoCornersCollinear(board, charuco_ids)) {
    detection->message = "the ChArUco corners found are collinear";
    return;
  }
  // Re-refine each corner with a tight tolerance (OpenCV refines to 0.1 px only), with a window
  // that stays inside the two squares' checker region and off the markers.
  const int corner_columns = spec.CornerColumns();
  std::vector<int> index_of(spec.NumCorners(), -1);
  for (std::size_t i = 0; i < charuco_ids.size(); ++i) index_of[charuco_ids[i]] = static_cast<int>(i);
  const double marker_gap_fraction = 0.5 * (spec.square_mm - spec.marker_mm) / spec.square_mm;
  std::vector<cv::Point2f> refined = charuco_corners;
  for (std::size_t i = 0; i < charuco_ids.size(); ++i) {
    const int id = charuco_ids[i];
    const int col = id % corner_columns;
    const int row = id / corner_columns;
    double spacing = 1e9;
    const std::array<std::pair<int, int>, 4> neighbours = {
        {{col - 1, row}, {col + 1, row}, {col, row - 1}, {col, row + 1}}};
    for (const auto& [c, r] : neighbours) {
      if (c < 0 || r < 0 || c >= corner_columns || r >= spec.CornerRows()) continue;
      const int j = index_of[r * corner_columns + c];
      if (j >= 0) spacing = std::min<double>(spacing, cv::norm(charuco_corners[j] - charuco_corners[i]));
    }
    if (spacing > 1e8) continue;  // isolated corner: keep OpenCV's refinement
    int half = options.subpixel_half_window_px;
    if (half == 0) {
      // The nearest marker corners sit diagonally at (gap, gap) from the chessboard corner: keep the
      // window well clear of the markers (0.6 gap; smaller windows measured best on rendered boards).
      half = std::clamp(
          static_cast<int>(std::floor(0.6 * marker_gap_fraction * spacing)), 2, AutoHalfWindow(spacing));
    }
    std::vector<cv::Point2f> one = {charuco_corners[i]};
    cv::cornerSubPix(grey,
                     one,
                     cv::Size(half, half),
                     cv::Size(-1, -1),
                     cv::TermCriteria(cv::TermCriteria::COUNT | cv::TermCriteria::EPS, 50, 1e-3));
    if (cv::norm(one[0] - charuco_corners[i]) < 0.5 * half) refined[i] = one[0];
  }
  std::vector<std::size_t> order(charuco_ids.size());
  for (std::size_t i = 0; i < order.size(); ++i) order[i] = i;
  std::sort(order.begin(), order.end(), [&](std::size_t a, std::size_t b) {
    return charuco_ids[a] < charuco_ids[b];
  });
  detection->found = true;
  for (std::size_t i : order) {
    detection->corner_ids.push_back(charuco_ids[i]);
    detection->corners_px.emplace_back(refined[i].x, refined[i].y);
  }
}

}  // namespace

BoardDetection BoardDetector::Detect(const cv::Mat& image, const CameraIntrinsics* intrinsics) const {
  const cv::Mat grey = ToGrey(image);
  BoardDetection detection;
  try {
    if (spec_.type == BoardType::kChessboard) {
      DetectChessboard(spec_, options_, grey, &detection);
    } else {
      DetectCharuco(spec_, options_, grey, impl_->dictionary, impl_->charuco, intrinsics, &detection);
    }
  } catch (const cv::Exception& e) {
    detection = BoardDetection();
    detection.message = std::string("OpenCV error during detection: ") + e.what();
  }
  return detection;
}

std::optional<BoardSpec> GuessChessboardSize(const cv::Mat& image, const BoardSpec& spec) {
  if (spec.type != BoardType::kChessboard) return std::nullopt;
  const cv::Mat grey = ToGrey(image);
  // The sector-based detector with CALIB_CB_LARGER grows a small seed pattern to the whole board
  // and reports its size in `meta` (columns x rows). Two seeds; the larger result wins.
  std::optional<BoardSpec> best;
  for (const cv::Size seed : {cv::Size(5, 4), cv::Size(4, 3)}) {
    std::vector<cv::Point2f> corners;
    cv::Mat meta;
    try {
      if (!cv::findChessboardCornersSB(grey, seed, corners, cv::CALIB_CB_LARGER, meta) || meta.empty())
        continue;
    } catch (const cv::Exception&) {
      continue;
    }
    int w = meta.cols, h = meta.rows;
    if ((w > h) != (spec.columns > spec.rows)) std::swap(w, h);  // keep the spec's orientation
    if (w < 3 || h < 3 || w == h) continue;
    if (!best || w * h > best->columns * best->rows) {
      best = spec;
      best->columns = w;
      best->rows = h;
    }
  }
  return best;
}

// ---------------------------------------------------------------------------------------------
// Drawing

BoardDrawing DrawBoard(const BoardSpec& spec, double pixels_per_mm, double margin_mm) {
  spec.Check();
  THROW_CHECK(pixels_per_mm > 0.0, "pixels_per_mm must be positive");
  THROW_CHECK_GE(margin_mm, 0.0, "margin_mm must be >= 0");
  const Eigen::Vector2d pattern_min = spec.PatternMin();
  const Eigen::Vector2d pattern_max = spec.PatternMax();
  const double width_px = (pattern_max.x() - pattern_min.x() + 2.0 * margin_mm) * pixels_per_mm;
  const double height_px = (pattern_max.y() - pattern_min.y() + 2.0 * margin_mm) * pixels_per_mm;
  THROW_CHECK(width_px <= 16384.0 && height_px <= 16384.0, "board drawing larger than 16384 px");
  BoardDrawing drawing;
  drawing.pixels_per_mm = pixels_per_mm;
  drawing.origin_px = (Eigen::Vector2d(margin_mm, margin_mm) - pattern_min) * pixels_per_mm;
  const int cols = std::max(1, static_cast<int>(std::ceil(width_px - 1e-9)));
  const int rows = std::max(1, static_cast<int>(std::ceil(height_px - 1e-9)));
  drawing.image = cv::Mat(rows, cols, CV_8U, cv::Scalar(255));
  const double s = spec.square_mm;
  auto board_of = [&](int u, int v) {
    return Eigen::Vector2d((u + 0.5 - drawing.origin_px.x()) / pixels_per_mm,
                           (v + 0.5 - drawing.origin_px.y()) / pixels_per_mm);
  };
  auto inside = [&](const Eigen::Vector2d& p) {
    return p.x() >= pattern_min.x() && p.y() >= pattern_min.y() && p.x() < pattern_max.x() &&
           p.y() < pattern_max.y();
  };
  for (int v = 0; v < rows; ++v) {
    std::uint8_t* row = drawing.image.ptr<std::uint8_t>(v);
    for (int u = 0; u < cols; ++u) {
      const Eigen::Vector2d p = board_of(u, v);
      if (!inside(p)) continue;
      // Square index with (0, 0) the black corner square of either layout.
      const int a = static_cast<int>(std::floor((p.x() - pattern_min.x()) / s));
      const int b = static_cast<int>(std::floor((p.y() - pattern_min.y()) / s));
      if ((a + b) % 2 == 0) row[u] = 0;
    }
  }
  if (spec.type == BoardType::kCharuco) {
    // Markers from OpenCV's own layout (corner 0 = the marker image's top-left, then clockwise).
    cv::Ptr<cv::aruco::Dictionary> dictionary =
        cv::aruco::getPredefinedDictionary(FindDictionary(spec.dictionary)->id);
    cv::Ptr<cv::aruco::CharucoBoard> board =
        cv::aruco::CharucoBoard::create(spec.columns,
                                        spec.rows,
                                        static_cast<float>(spec.square_mm),
                                        static_cast<float>(spec.marker_mm),
                                        dictionary);
    const int cells = dictionary->markerSize + 2;
    for (std::size_t m = 0; m < board->objPoints.size(); ++m) {
      cv::Mat bits;
      cv::aruco::drawMarker(dictionary, board->ids[m], cells, bits, 1);
      const std::vector<cv::Point3f>& c = board->objPoints[m];
      const Eigen::Vector2d c0(c[0].x, c[0].y);
      const Eigen::Vector2d ex = Eigen::Vector2d(c[1].x, c[1].y) - c0;
      const Eigen::Vector2d ey = Eigen::Vector2d(c[3].x, c[3].y) - c0;
      double min_x = 1e18, min_y = 1e18, max_x = -1e18, max_y = -1e18;
      for (const cv::Point3f& q : c) {
        min_x = std::min<double>(min_x, q.x);
        min_y = std::min<double>(min_y, q.y);
        max_x = std::max<double>(max_x, q.x);
        max_y = std::max<double>(max_y, q.y);
      }
      const int u0 =
          std::max(0, static_cast<int>(std::floor(min_x * pixels_per_mm + drawing.origin_px.x())) - 1);
      const int u1 =
          std::min(cols - 1, static_cast<int>(std::ceil(max_x * pixels_per_mm + drawing.origin_px.x())) + 1);
      const int v0 =
          std::max(0, static_cast<int>(std::floor(min_y * pixels_per_mm + drawing.origin_px.y())) - 1);
      const int v1 =
          std::min(rows - 1, static_cast<int>(std::ceil(max_y * pixels_per_mm + drawing.origin_px.y())) + 1);
      for (int v = v0; v <= v1; ++v) {
        for (int u = u0; u <= u1; ++u) {
          const Eigen::Vector2d d = board_of(u, v) - c0;
          const double lx = d.dot(ex) / ex.squaredNorm();
          const double ly = d.dot(ey) / ey.squaredNorm();
          if (lx < 0.0 || ly < 0.0 || lx >= 1.0 || ly >= 1.0) continue;
          const int bx = std::min(cells - 1, static_cast<int>(lx * cells));
          const int by = std::min(cells - 1, static_cast<int>(ly * cells));
          drawing.image.at<std::uint8_t>(v, u) = bits.at<std::uint8_t>(by, bx);
        }
      }
    }
  }
  return drawing;
}

std::vector<std::optional<Eigen::Vector2d>> ProjectBoardCorners(const BoardSpec& spec,
                                                                const CameraIntrinsics& intrinsics,
                                                                const Rigid3d& camera_from_board) {
  std::vector<std::optional<Eigen::Vector2d>> pixels;
  for (const Eigen::Vector3d& corner : spec.CornerPositions()) {
    pixels.push_back(Project(intrinsics, camera_from_board * corner));
  }
  return pixels;
}

cv::Mat DrawBoardDetection(const cv::Mat& image,
                           const BoardDetection& detection,
                           const std::vector<std::optional<Eigen::Vector2d>>& reprojected) {
  cv::Mat out;
  if (image.channels() == 1) {
    cv::cvtColor(image, out, cv::COLOR_GRAY2BGR);
  } else if (image.channels() == 4) {
    cv::cvtColor(image, out, cv::COLOR_BGRA2BGR);
  } else {
    out = image.clone();
  }
  if (out.depth() != CV_8U) out.convertTo(out, CV_8U);
  const int radius = std::max(3, out.cols / 320);
  for (std::size_t i = 0; i < detection.corners_px.size(); ++i) {
    const cv::Point2d p(detection.corners_px[i].x(), detection.corners_px[i].y());
    const cv::Scalar colour = detection.corner_ids[i] == 0 ? cv::Scalar(0, 0, 255) : cv::Scalar(0, 200, 0);
    cv::circle(out, p, radius, colour, 1, cv::LINE_AA);
  }
  for (const std::optional<Eigen::Vector2d>& p : reprojected) {
    if (!p) continue;
    const cv::Point2d c(p->x(), p->y());
    cv::line(
        out, c - cv::Point2d(radius, 0), c + cv::Point2d(radius, 0), cv::Scalar(255, 0, 0), 1, cv::LINE_AA);
    cv::line(
        out, c - cv::Point2d(0, radius), c + cv::Point2d(0, radius), cv::Scalar(255, 0, 0), 1, cv::LINE_AA);
  }
  return out;
}

}  // namespace kinmocap
