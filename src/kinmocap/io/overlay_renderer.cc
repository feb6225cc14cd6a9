#include "kinmocap/io/overlay_renderer.h"

#include "kinmocap/camera/projection.h"
#include "kinmocap/io/file_util.h"
#include "kinmocap/util/check.h"

#include <algorithm>
#include <cmath>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

namespace kinmocap {
namespace {

constexpr int kShift = 4;  // sub-pixel bits for OpenCV drawing
constexpr double kShiftScale = 1 << kShift;
constexpr double kMinDepthMm = 100.0;   // grid pieces nearer the camera plane are skipped
constexpr double kGridPieceMm = 100.0;  // grid lines are drawn in pieces this long

struct Canvas {
  cv::Mat image;
  CameraIntrinsics intrinsics;
  double pixel_limit = 0.0;  // |u|, |v| beyond this are not drawn (keeps fixed-point coordinates in range)
};

// Fixed-point pixel (kShift fractional bits) of a 3-D point, or nullopt.
std::optional<cv::Point> ProjectToCanvas(const Canvas& canvas, const Eigen::Vector3d& point_in_color_mm) {
  const std::optional<Eigen::Vector2d> pixel = Project(canvas.intrinsics, point_in_color_mm);
  if (!pixel || !pixel->allFinite() || std::abs(pixel->x()) > canvas.pixel_limit ||
      std::abs(pixel->y()) > canvas.pixel_limit) {
    return std::nullopt;
  }
  return cv::Point(static_cast<int>(std::lround(pixel->x() * kShiftScale)),
                   static_cast<int>(std::lround(pixel->y() * kShiftScale)));
}

void DrawGrid(Canvas& canvas, const FloorPlane& floor, const OverlayOptions& options) {
  const double normal_norm = floor.normal.norm();
  THROW_CHECK_GT(normal_norm, 0.0, "floor normal must not be zero");
  const Eigen::Vector3d n = floor.normal / normal_norm;
  Eigen::Vector3d u = Eigen::Vector3d::UnitX() - n * n.x();
  if (u.norm() < 0.1) u = Eigen::Vector3d::UnitZ() - n * n.z();
  u.normalize();
  const Eigen::Vector3d v = n.cross(u);
  const int cells = static_cast<int>(std::floor(options.grid_half_extent_mm / options.grid_spacing_mm));
  const double extent = cells * options.grid_spacing_mm;
  const int pieces = std::max(1, static_cast<int>(std::ceil(2.0 * extent / kGridPieceMm)));

  const auto draw_line = [&](const Eigen::Vector3d& from, const Eigen::Vector3d& to, int thickness) {
    std::optional<cv::Point> previous;
    for (int k = 0; k <= pieces; ++k) {
      const Eigen::Vector3d p = from + (to - from) * (static_cast<double>(k) / pieces);
      const std::optional<cv::Point> current =
          p.z() > kMinDepthMm ? ProjectToCanvas(canvas, p) : std::nullopt;
      if (previous && current) {
        cv::line(canvas.image, *previous, *current, options.grid_color_bgr, thickness, cv::LINE_AA, kShift);
      }
      previous = current;
    }
  };
  for (int i = -cells; i <= cells; ++i) {
    const double offset = i * options.grid_spacing_mm;
    const int thickness = i == 0 ? 2 : 1;  // the lines through the centre point stand out
    draw_line(floor.point_mm + offset * u - extent * v, floor.point_mm + offset * u + extent * v, thickness);
    draw_line(floor.point_mm + offset * v - extent * u, floor.point_mm + offset * v + extent * u, thickness);
  }
}

void DrawSkeleton(Canvas& canvas,
                  const OverlaySkeleton& skeleton,
                  const cv::Scalar& color,
                  int bone_thickness_px,
                  int joint_radius_px,
                  bool outline,
                  const OverlayOptions& options) {
  std::array<std::optional<cv::Point>, kNumJoints> pixel{};
  for (int j = 0; j < kNumJoints; ++j) {
    if (skeleton.confidence[j] < options.min_confidence) continue;
    pixel[j] = ProjectToCanvas(canvas, skeleton.position_mm[j].cast<double>());
  }
  for (const Bone& bone : Bones()) {
    const auto& a = pixel[Index(bone.parent)];
    const auto& b = pixel[Index(bone.child)];
    if (a && b) cv::line(canvas.image, *a, *b, color, bone_thickness_px, cv::LINE_AA, kShift);
  }
  const int radius = joint_radius_px << kShift;
  for (int j = 0; j < kNumJoints; ++j) {
    if (!pixel[j]) continue;
    if (skeleton.confidence[j] >= Confidence::kMedium) {
      if (outline)
        cv::circle(
            canvas.image, *pixel[j], radius + (1 << kShift), cv::Scalar(0, 0, 0), 2, cv::LINE_AA, kShift);
      cv::circle(canvas.image, *pixel[j], radius, color, cv::FILLED, cv::LINE_AA, kShift);
    } else {
      cv::circle(canvas.image, *pixel[j], radius, color, 2, cv::LINE_AA, kShift);  // LOW: hollow ring
    }
  }
}

// Darkens a rectangle (clipped to the image) so that text over it reads on any background.
void ShadeRect(cv::Mat& image, cv::Rect rect) {
  rect &= cv::Rect(0, 0, image.cols, image.rows);
  if (rect.area() <= 0) return;
  cv::Mat roi = image(rect);
  roi.convertTo(roi, -1, 0.35, 0.0);
}

void DrawLegend(Canvas& canvas,
                const std::vector<std::pair<std::string, cv::Scalar>>& entries,
                double font_scale,
                const OverlayOptions& options) {
  if (entries.empty()) return;
  const int font = cv::FONT_HERSHEY_SIMPLEX;
  const int thickness = std::max(1, static_cast<int>(std::lround(font_scale * 1.7)));
  int baseline = 0;
  const cv::Size probe = cv::getTextSize("Ag", font, font_scale, thickness, &baseline);
  const int line_height = probe.height + baseline + 8;
  const int swatch = 2 * line_height;
  int text_width = 0;
  for (const auto& [label, color] : entries) {
    text_width = std::max(text_width, cv::getTextSize(label, font, font_scale, thickness, &baseline).width);
  }
  const int pad = 8;
  const cv::Rect box(
      10, 10, pad * 3 + swatch + text_width, pad * 2 + line_height * static_cast<int>(entries.size()));
  ShadeRect(canvas.image, box);
  for (std::size_t i = 0; i < entries.size(); ++i) {
    const int y = box.y + pad + static_cast<int>(i) * line_height + line_height / 2;
    cv::line(canvas.image,
             cv::Point(box.x + pad, y),
             cv::Point(box.x + pad + swatch, y),
             entries[i].second,
             std::max(2, line_height / 4),
             cv::LINE_AA);
    cv::putText(canvas.image,
                entries[i].first,
                cv::Point(box.x + 2 * pad + swatch, y + probe.height / 2),
                font,
                font_scale,
                options.text_color_bgr,
                thickness,
                cv::LINE_AA);
  }
}

void DrawCaption(Canvas& canvas,
                 const std::string& caption,
                 double font_scale,
                 const OverlayOptions& options) {
  if (caption.empty()) return;
  const int font = cv::FONT_HERSHEY_SIMPLEX;
  const int thickness = std::max(1, static_cast<int>(std::lround(font_scale * 1.7)));
  int baseline = 0;
  const cv::Size size = cv::getTextSize(caption, font, font_scale, thickness, &baseline);
  const int pad = 8;
  const int strip_height = size.height + baseline + 2 * pad;
  ShadeRect(canvas.image, cv::Rect(0, canvas.image.rows - strip_height, canvas.image.cols, strip_height));
  cv::putText(canvas.image,
              caption,
              cv::Point(pad + 2, canvas.image.rows - pad - baseline),
              font,
              font_scale,
              options.text_color_bgr,
              thickness,
              cv::LINE_AA);
}

}  // namespace

OverlaySkeleton OverlaySkeletonFromBody(std::string label,
                                        const Body& body_in_device_depth,
                                        const Rigid3d& master_color_from_device_depth) {
  OverlaySkeleton skeleton;
  skeleton.label = std::move(label);
  for (int j = 0; j < kNumJoints; ++j) {
    skeleton.position_mm[j] = master_color_from_device_depth * body_in_device_depth.joints[j].position_mm;
    skeleton.confidence[j] = body_in_device_depth.joints[j].confidence;
  }
  return skeleton;
}

OverlaySkeleton OverlaySkeletonFromFused(std::string label, const FusedBody& body) {
  OverlaySkeleton skeleton;
  skeleton.label = std::move(label);
  for (int j = 0; j < kNumJoints; ++j) {
    skeleton.position_mm[j] = body.joints[j].position_mm;
    skeleton.confidence[j] = body.joints[j].confidence;
  }
  return skeleton;
}

FloorPlane FloorPlaneFromRigid(const Rigid3d& master_color_from_floor,
                               const Eigen::Vector3d& normal_in_floor) {
  THROW_CHECK_GT(normal_in_floor.norm(), 0.0, "floor normal must not be zero");
  FloorPlane floor;
  floor.point_mm = master_color_from_floor.translation_mm;
  floor.normal = master_color_from_floor.rotation * normal_in_floor.normalized();
  return floor;
}

void OverlayOptions::Check() const {
  THROW_CHECK_GE(static_cast<int>(min_confidence), static_cast<int>(Confidence::kLow), "min_confidence");
  THROW_CHECK_LE(static_cast<int>(min_confidence), static_cast<int>(Confidence::kHigh), "min_confidence");
  THROW_CHECK_GE(device_bone_thickness_px, 1, "device_bone_thickness_px");
  THROW_CHECK_GE(fused_bone_thickness_px, 1, "fused_bone_thickness_px");
  THROW_CHECK_GE(device_joint_radius_px, 2, "device_joint_radius_px");
  THROW_CHECK_GE(fused_joint_radius_px, 2, "fused_joint_radius_px");
  THROW_CHECK_GT(grid_spacing_mm, 0.0, "grid_spacing_mm");
  THROW_CHECK_GE(grid_half_extent_mm, grid_spacing_mm, "grid_half_extent_mm");
  THROW_CHECK_GT(text_scale, 0.0, "text_scale");
  THROW_CHECK(!device_colors_bgr.empty(), "device_colors_bgr must not be empty");
}

cv::Mat RenderOverlay(const OverlayInput& input, const OverlayOptions& options) {
  options.Check();
  const int width = input.master_color.width;
  const int height = input.master_color.height;
  THROW_CHECK_GT(width, 0, "master colour intrinsics need an image size");
  THROW_CHECK_GT(height, 0, "master colour intrinsics need an image size");

  Canvas canvas;
  canvas.intrinsics = options.use_distortion ? input.master_color : input.master_color.WithoutDistortion();
  canvas.pixel_limit = 8.0 * std::max(width, height);
  const bool has_image = !input.master_color_image.empty();
  if (has_image) {
    const cv::Mat& image = input.master_color_image;
    THROW_CHECK(image.cols == width && image.rows == height, "colour image size differs from the intrinsics");
    THROW_CHECK(image.type() == CV_8UC3 || image.type() == CV_8UC4, "colour image must be 8-bit BGR or BGRA");
    if (image.type() == CV_8UC4) {
      cv::cvtColor(image, canvas.image, cv::COLOR_BGRA2BGR);
    } else {
      canvas.image = image.clone();
    }
  } else {
    canvas.image = cv::Mat(height, width, CV_8UC3, options.background_bgr);
  }
  if (input.floor && (!has_image || options.draw_grid_on_image)) DrawGrid(canvas, *input.floor, options);

  std::vector<std::pair<std::string, cv::Scalar>> legend;
  for (std::size_t d = 0; d < input.device_skeletons.size(); ++d) {
    if (!input.device_skeletons[d]) continue;
    const cv::Scalar& color = options.device_colors_bgr[d % options.device_colors_bgr.size()];
    DrawSkeleton(canvas,
                 *input.device_skeletons[d],
                 color,
                 options.device_bone_thickness_px,
                 options.device_joint_radius_px,
                 /*outline=*/false,
                 options);
    legend.emplace_back(input.device_skeletons[d]->label, color);
  }
  for (const auto& [d, skeleton] : input.more_device_skeletons) {
    THROW_CHECK_GE(d, 0, "more_device_skeletons: device index must not be negative");
    const cv::Scalar& color =
        options.device_colors_bgr[static_cast<std::size_t>(d) % options.device_colors_bgr.size()];
    DrawSkeleton(canvas,
                 skeleton,
                 color,
                 options.device_bone_thickness_px,
                 options.device_joint_radius_px,
                 /*outline=*/false,
                 options);
  }
  const auto draw_fused = [&](const OverlaySkeleton& skeleton) {
    DrawSkeleton(canvas,
                 skeleton,
                 options.fused_color_bgr,
                 options.fused_bone_thickness_px,
                 options.fused_joint_radius_px,
                 /*outline=*/true,
                 options);
  };
  if (input.fused) {
    draw_fused(*input.fused);
    legend.emplace_back(input.fused->label, options.fused_color_bgr);
  }
  for (const OverlaySkeleton& skeleton : input.more_fused) draw_fused(skeleton);
  const double font_scale = options.text_scale * height / 720.0;
  if (options.draw_legend) DrawLegend(canvas, legend, font_scale, options);
  DrawCaption(canvas, input.caption, font_scale, options);
  return canvas.image;
}

Status WriteOverlayPng(const std::filesystem::path& path, const cv::Mat& image) {
  if (image.empty()) return InvalidArgumentError("cannot write '" + path.string() + "': empty overlay image");
  std::vector<unsigned char> bytes;
  try {
    if (!cv::imencode(".png", image, bytes)) {
      return InvalidArgumentError("cannot write '" + path.string() + "': PNG encoding failed");
    }
  } catch (const cv::Exception& e) {
    return InvalidArgumentError("cannot write '" + path.string() + "': PNG encoding failed: " + e.what());
  }
  return WriteFileAtomically(path,
                             std::string_view(reinterpret_cast<const char*>(bytes.data()), bytes.size()));
}

}  // namespace kinmocap
