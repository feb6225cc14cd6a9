#include "kinmocap/sim/board_renderer.h"

#include "kinmocap/camera/projection.h"
#include "kinmocap/sim/random.h"
#include "kinmocap/util/check.h"

#include <algorithm>
#include <atomic>
#include <cmath>
#include <limits>
#include <opencv2/imgproc.hpp>
#include <thread>
#include <utility>

namespace kinmocap {
namespace {

// Sub-stream purposes of this file (distinct from sim/random.h's simulator purposes).
constexpr std::uint64_t kStreamBoardImage = 0xB0A2D001;
constexpr std::uint64_t kStreamBoardPose = 0xB0A2D002;

constexpr float kNaN = std::numeric_limits<float>::quiet_NaN();

// Runs body(i) for i in [0, count) on up to `threads` threads.
template <typename Body>
void ParallelFor(int count, int threads, const Body& body) {
  std::atomic<int> next{0};
  auto worker = [&]() {
    for (int i = next++; i < count; i = next++) body(i);
  };
  const int n = std::max(1, std::min(threads, count));
  std::vector<std::thread> pool;
  for (int i = 1; i < n; ++i) pool.emplace_back(worker);
  worker();
  for (std::thread& t : pool) t.join();
}

}  // namespace

void BoardRendererOptions::Check() const {
  for (double level : {ink_level, paper_level, background_level, back_level, occluder_level}) {
    THROW_CHECK(level >= 0.0 && level <= 255.0, "grey levels must be in [0, 255]");
  }
  THROW_CHECK_LT(ink_level, paper_level, "ink must be darker than paper");
  THROW_CHECK(occlusion_probability >= 0.0 && occlusion_probability <= 1.0,
              "occlusion_probability must be in [0, 1]");
  THROW_CHECK_GE(blur_sigma_px, 0.0, "blur_sigma_px must be >= 0");
  THROW_CHECK_GE(noise_sigma, 0.0, "noise_sigma must be >= 0");
  THROW_CHECK_GE(num_threads, 1, "num_threads must be >= 1");
}

void BoardSequenceOptions::Check() const {
  THROW_CHECK_GT(frame_period.count(), 0, "frame_period must be positive");
  THROW_CHECK_GE(subordinate_delay.count(), 0, "subordinate_delay must be >= 0");
  THROW_CHECK_GE(num_threads, 1, "num_threads must be >= 1");
}

void BoardMotionOptions::Check() const {
  THROW_CHECK(position_spread_mm.minCoeff() >= 0.0, "position_spread_mm must be >= 0");
  THROW_CHECK(max_tilt_deg >= 0.0 && max_tilt_deg <= 60.0, "max_tilt_deg must be in [0, 60]");
  THROW_CHECK(max_roll_deg >= 0.0 && max_roll_deg <= 180.0, "max_roll_deg must be in [0, 180]");
  THROW_CHECK_GE(min_cameras, 1, "min_cameras must be >= 1");
  THROW_CHECK(min_visible_fraction > 0.0 && min_visible_fraction <= 1.0,
              "min_visible_fraction must be in (0, 1]");
  THROW_CHECK(max_obliquity_deg > 0.0 && max_obliquity_deg <= 89.0, "max_obliquity_deg must be in (0, 89]");
  THROW_CHECK_GE(max_attempts_per_view, 1, "max_attempts_per_view must be >= 1");
}

// Normalized undistorted ray (x, y, 1) of every pixel corner: (width + 1) x (height + 1), the
// corner (c, r) at pixel coordinates (c − 0.5, r − 0.5); NaN where the lens model has no ray.
struct BoardRenderer::RayTable {
  int columns = 0;
  int rows = 0;
  std::vector<float> x;
  std::vector<float> y;
};

std::vector<BoardRenderCamera> ColorCamerasOfRig(const std::vector<SimulatedDevice>& devices,
                                                 ColorResolution resolution) {
  std::vector<BoardRenderCamera> cameras;
  for (const SimulatedDevice& device : devices) {
    THROW_CHECK(device.info.calibration.has_value(),
                "ColorCamerasOfRig: a device without factory calibration");
    const FactoryCalibration& factory = *device.info.calibration;
    BoardRenderCamera camera;
    camera.name = device.info.serial;
    camera.intrinsics = factory.ColorIntrinsics(resolution);
    camera.world_from_camera = device.world_from_device_depth * factory.color_from_depth.Inverse();
    cameras.push_back(camera);
  }
  return cameras;
}

BoardRenderer::BoardRenderer(BoardTexture texture,
                             std::vector<BoardRenderCamera> cameras,
                             BoardRendererOptions options)
    : texture_(std::move(texture)), cameras_(std::move(cameras)), options_(options) {
  options_.Check();
  THROW_CHECK(!texture_.image.empty() && texture_.image.type() == CV_8UC1,
              "the board texture must be 8-bit grey");
  THROW_CHECK(texture_.pixels_per_mm > 0.0, "texture pixels_per_mm must be positive");
  cv::Mat levels;
  texture_.image.convertTo(
      levels, CV_64F, (options_.paper_level - options_.ink_level) / 255.0, options_.ink_level);
  cv::integral(levels, summed_area_, CV_64F);
  for (const BoardRenderCamera& camera : cameras_) {
    const CameraIntrinsics& in = camera.intrinsics;
    THROW_CHECK(in.width > 0 && in.height > 0, "camera " + camera.name + ": image size must be positive");
    THROW_CHECK(in.model == DistortionModel::kBrownConrady || in.model == DistortionModel::kRational6KT,
                "camera " + camera.name + ": intrinsics cannot be projected");
    auto table = std::make_unique<RayTable>();
    table->columns = in.width + 1;
    table->rows = in.height + 1;
    table->x.assign(static_cast<std::size_t>(table->columns) * table->rows, kNaN);
    table->y.assign(table->x.size(), kNaN);
    RayTable* t = table.get();
    // Exact undistortion on a coarse grid of pixel corners, then per corner a bilinear start and
    // Newton steps on the distortion model (machine precision after one or two steps); the full
    // iterative Undistort only where that does not converge.
    constexpr int kStep = 8;
    const int coarse_columns = (t->columns - 1 + kStep - 1) / kStep + 1;
    const int coarse_rows = (t->rows - 1 + kStep - 1) / kStep + 1;
    auto coarse_pixel = [&](int index, int limit) { return std::min(index * kStep, limit - 1); };
    std::vector<std::optional<Eigen::Vector2d>> coarse(static_cast<std::size_t>(coarse_columns) *
                                                       coarse_rows);
    auto distorted_of = [&](double c, double r) {
      return Eigen::Vector2d((c - 0.5 - in.cx) / in.fx, (r - 0.5 - in.cy) / in.fy);
    };
    ParallelFor(coarse_rows, options_.num_threads, [&](int gr) {
      for (int gc = 0; gc < coarse_columns; ++gc) {
        coarse[static_cast<std::size_t>(gr) * coarse_columns + gc] =
            Undistort(in, distorted_of(coarse_pixel(gc, t->columns), coarse_pixel(gr, t->rows)));
      }
    });
    ParallelFor(t->rows, options_.num_threads, [&](int r) {
      const int gr = std::min(r / kStep, coarse_rows - 2);
      const int r0 = coarse_pixel(gr, t->rows), r1 = coarse_pixel(gr + 1, t->rows);
      const double fr = r1 > r0 ? static_cast<double>(r - r0) / (r1 - r0) : 0.0;
      for (int c = 0; c < t->columns; ++c) {
        const int gc = std::min(c / kStep, coarse_columns - 2);
        const int c0 = coarse_pixel(gc, t->columns), c1 = coarse_pixel(gc + 1, t->columns);
        const double fc = c1 > c0 ? static_cast<double>(c - c0) / (c1 - c0) : 0.0;
        const auto& q00 = coarse[static_cast<std::size_t>(gr) * coarse_columns + gc];
        const auto& q10 = coarse[static_cast<std::size_t>(gr) * coarse_columns + gc + 1];
        const auto& q01 = coarse[static_cast<std::size_t>(gr + 1) * coarse_columns + gc];
        const auto& q11 = coarse[static_cast<std::size_t>(gr + 1) * coarse_columns + gc + 1];
        const Eigen::Vector2d target = distorted_of(c, r);
        std::optional<Eigen::Vector2d> ray;
        if (q00 && q10 && q01 && q11) {
          Eigen::Vector2d x = (1 - fr) * ((1 - fc) * *q00 + fc * *q10) + fr * ((1 - fc) * *q01 + fc * *q11);
          for (int iteration = 0; iteration < 4; ++iteration) {
            Eigen::Matrix2d jacobian;
            const std::optional<Eigen::Vector2d> value = DistortWithJacobian(in, x, &jacobian);
            if (!value || !(jacobian.determinant() > 0.0)) break;
            const Eigen::Vector2d residual = target - *value;
            if (residual.norm() < 1e-12) {
              ray = x;
              break;
            }
            x += jacobian.inverse() * residual;
          }
        }
        if (!ray) ray = Undistort(in, target);
        if (!ray) continue;
        const std::size_t i = static_cast<std::size_t>(r) * t->columns + c;
        t->x[i] = static_cast<float>(ray->x());
        t->y[i] = static_cast<float>(ray->y());
      }
    });
    rays_.push_back(std::move(table));
  }
}

BoardRenderer::~BoardRenderer() = default;

cv::Mat BoardRenderer::Render(int camera_index,
                              const Rigid3d& world_from_board,
                              std::uint64_t noise_seed) const {
  THROW_CHECK(camera_index >= 0 && camera_index < num_cameras(), "camera index out of range");
  const BoardRenderCamera& camera = cameras_[camera_index];
  const CameraIntrinsics& in = camera.intrinsics;
  const RayTable& rays = *rays_[camera_index];
  internal::SimRandom rng(
      internal::SubstreamSeed(noise_seed, kStreamBoardImage, static_cast<std::uint64_t>(camera_index)));
  const double background = options_.background_level;
  cv::Mat image(in.height, in.width, CV_32F, cv::Scalar(background));

  const Rigid3d camera_from_board = camera.world_from_camera.Inverse() * world_from_board;
  const Eigen::Matrix3d r = camera_from_board.RotationMatrix();
  const Eigen::Vector3d t = camera_from_board.translation_mm;
  const Eigen::Vector3d normal = r.col(2);
  const double normal_dot_t = normal.dot(t);
  // The printed face (board -z side) faces the camera when the camera centre has board z < 0.
  const bool front = normal_dot_t > 0.0;
  const Eigen::Vector3d q = r.transpose() * t;
  const Eigen::Vector3d a = r.row(0).transpose(), b = r.row(1).transpose(), c = r.row(2).transpose();

  // Texture (plate) extent in texels and in board mm.
  const double ppm = texture_.pixels_per_mm;
  const double texture_width = texture_.image.cols;
  const double texture_height = texture_.image.rows;
  const double x0_mm = -texture_.origin_px.x() / ppm, x1_mm = (texture_width - texture_.origin_px.x()) / ppm;
  const double y0_mm = -texture_.origin_px.y() / ppm, y1_mm = (texture_height - texture_.origin_px.y()) / ppm;

  // Image region of the plate: its outline, densely sampled and projected.
  int u0 = 0, u1 = in.width - 1, v0 = 0, v1 = in.height - 1;
  {
    bool whole_image = false;
    double umin = 1e18, umax = -1e18, vmin = 1e18, vmax = -1e18;
    constexpr int kSamples = 64;
    for (int edge = 0; edge < 4 && !whole_image; ++edge) {
      for (int i = 0; i <= kSamples; ++i) {
        const double f = static_cast<double>(i) / kSamples;
        Eigen::Vector3d p;
        switch (edge) {
          case 0:
            p = {x0_mm + f * (x1_mm - x0_mm), y0_mm, 0};
            break;
          case 1:
            p = {x0_mm + f * (x1_mm - x0_mm), y1_mm, 0};
            break;
          case 2:
            p = {x0_mm, y0_mm + f * (y1_mm - y0_mm), 0};
            break;
          default:
            p = {x1_mm, y0_mm + f * (y1_mm - y0_mm), 0};
            break;
        }
        const Eigen::Vector3d in_camera = camera_from_board * p;
        if (in_camera.z() <= 1.0) {
          whole_image = true;
          break;
        }
        const std::optional<Eigen::Vector2d> pixel = Project(in, in_camera);
        if (!pixel) {
          whole_image = true;
          break;
        }
        umin = std::min(umin, pixel->x());
        umax = std::max(umax, pixel->x());
        vmin = std::min(vmin, pixel->y());
        vmax = std::max(vmax, pixel->y());
      }
    }
    if (!whole_image) {
      u0 = std::max(0, static_cast<int>(std::floor(umin)) - 2);
      u1 = std::min(in.width - 1, static_cast<int>(std::ceil(umax)) + 2);
      v0 = std::max(0, static_cast<int>(std::floor(vmin)) - 2);
      v1 = std::min(in.height - 1, static_cast<int>(std::ceil(vmax)) + 2);
    }
  }

  if (u0 <= u1 && v0 <= v1) {
    // Texture coordinates of the pixel corners of the region.
    const int grid_columns = u1 - u0 + 2;
    const int grid_rows = v1 - v0 + 2;
    std::vector<float> tu(static_cast<std::size_t>(grid_columns) * grid_rows, kNaN);
    std::vector<float> tv(tu.size(), kNaN);
    for (int gr = 0; gr < grid_rows; ++gr) {
      for (int gc = 0; gc < grid_columns; ++gc) {
        const std::size_t ray_index = static_cast<std::size_t>(v0 + gr) * rays.columns + (u0 + gc);
        const double x = rays.x[ray_index];
        const double y = rays.y[ray_index];
        if (std::isnan(x)) continue;
        const double denominator = normal.x() * x + normal.y() * y + normal.z();
        if (std::abs(denominator) < 1e-12) continue;
        const double lambda = normal_dot_t / denominator;
        if (!(lambda > 0.0)) continue;
        const Eigen::Vector3d board = lambda * (x * a + y * b + c) - q;
        const std::size_t i = static_cast<std::size_t>(gr) * grid_columns + gc;
        tu[i] = static_cast<float>(board.x() * ppm + texture_.origin_px.x());
        tv[i] = static_cast<float>(board.y() * ppm + texture_.origin_px.y());
      }
    }
    const cv::Mat& sat = summed_area_;
    const int sat_columns = sat.cols;
    const double* sat_data = sat.ptr<double>(0);
    auto summed = [&](double u, double v) {
      // Exact for a piecewise-constant texture: the integral is bilinear inside each texel.
      const int j = std::min(static_cast<int>(u), texture_.image.cols - 1);
      const int i = std::min(static_cast<int>(v), texture_.image.rows - 1);
      const double fu = u - j;
      const double fv = v - i;
      const double* row0 = sat_data + static_cast<std::size_t>(i) * sat_columns + j;
      const double* row1 = row0 + sat_columns;
      return (1 - fv) * ((1 - fu) * row0[0] + fu * row0[1]) + fv * ((1 - fu) * row1[0] + fu * row1[1]);
    };
    for (int gr = 0; gr + 1 < grid_rows; ++gr) {
      float* out = image.ptr<float>(v0 + gr);
      for (int gc = 0; gc + 1 < grid_columns; ++gc) {
        const std::size_t i00 = static_cast<std::size_t>(gr) * grid_columns + gc;
        const std::size_t i10 = i00 + 1, i01 = i00 + grid_columns, i11 = i01 + 1;
        const float us[4] = {tu[i00], tu[i10], tu[i01], tu[i11]};
        const float vs[4] = {tv[i00], tv[i10], tv[i01], tv[i11]};
        if (std::isnan(us[0]) || std::isnan(us[1]) || std::isnan(us[2]) || std::isnan(us[3])) continue;
        double umin = us[0], umax = us[0], vmin = vs[0], vmax = vs[0];
        for (int k = 1; k < 4; ++k) {
          umin = std::min<double>(umin, us[k]);
          umax = std::max<double>(umax, us[k]);
          vmin = std::min<double>(vmin, vs[k]);
          vmax = std::max<double>(vmax, vs[k]);
        }
        if (umax - umin < 1e-3) {
          const double m = 0.5 * (umin + umax);
          umin = m - 5e-4;
          umax = m + 5e-4;
        }
        if (vmax - vmin < 1e-3) {
          const double m = 0.5 * (vmin + vmax);
          vmin = m - 5e-4;
          vmax = m + 5e-4;
        }
        const double area = (umax - umin) * (vmax - vmin);
        const double cu0 = std::clamp(umin, 0.0, texture_width), cu1 = std::clamp(umax, 0.0, texture_width);
        const double cv0 = std::clamp(vmin, 0.0, texture_height), cv1 = std::clamp(vmax, 0.0, texture_height);
        const double covered = (cu1 - cu0) * (cv1 - cv0);
        if (covered <= 0.0) continue;
        double value = 0.0;
        if (front) {
          const double sum = summed(cu1, cv1) - summed(cu0, cv1) - summed(cu1, cv0) + summed(cu0, cv0);
          value = (sum + (area - covered) * background) / area;
        } else {
          value = (covered * options_.back_level + (area - covered) * background) / area;
        }
        out[u0 + gc] = static_cast<float>(value);
      }
    }
    if (options_.occlusion_probability > 0.0 && rng.Bernoulli(options_.occlusion_probability)) {
      const double extent = u1 - u0 + 1;
      const double width = rng.Uniform(0.25, 0.5) * extent;
      const int start = static_cast<int>(u0 + rng.Uniform(0.0, extent - width));
      const int end = std::min(in.width - 1, static_cast<int>(start + width));
      image(cv::Rect(start, 0, end - start + 1, in.height)).setTo(cv::Scalar(options_.occluder_level));
    }
  }
  if (options_.blur_sigma_px > 0.0) cv::GaussianBlur(image, image, cv::Size(0, 0), options_.blur_sigma_px);
  if (options_.noise_sigma > 0.0) {
    // OpenCV's generator (vectorized; deterministic per seed for a given OpenCV version).
    cv::Mat noise(image.size(), CV_32F);
    cv::RNG noise_rng(rng.Next());
    noise_rng.fill(noise, cv::RNG::NORMAL, 0.0, options_.noise_sigma);
    image += noise;
  }
  cv::Mat out;
  image.convertTo(out, CV_8U);
  return out;
}

BoardSequence RenderBoardSequence(const BoardRenderer& renderer,
                                  const std::vector<Rigid3d>& world_from_board,
                                  const BoardSequenceOptions& options) {
  options.Check();
  const int cameras = renderer.num_cameras();
  const int views = static_cast<int>(world_from_board.size());
  BoardSequence sequence;
  sequence.world_from_board = world_from_board;
  sequence.images.assign(cameras, std::vector<cv::Mat>(views));
  sequence.timestamps.assign(cameras, std::vector<std::chrono::microseconds>(views));
  for (int d = 0; d < cameras; ++d) {
    for (int v = 0; v < views; ++v) {
      sequence.timestamps[d][v] = options.start + v * options.frame_period + d * options.subordinate_delay;
    }
  }
  ParallelFor(cameras * views, options.num_threads, [&](int item) {
    const int v = item / cameras;
    const int d = item % cameras;
    sequence.images[d][v] = renderer.Render(
        d,
        world_from_board[v],
        internal::SubstreamSeed(options.noise_seed, kStreamBoardImage, static_cast<std::uint64_t>(v)));
  });
  return sequence;
}

int CountVisibleCorners(const CameraIntrinsics& intrinsics,
                        const Rigid3d& camera_from_board,
                        const std::vector<Eigen::Vector3d>& corners_in_board,
                        double border_px) {
  const Eigen::Vector3d camera_in_board = camera_from_board.Inverse().translation_mm;
  if (!(camera_in_board.z() < 0.0)) return 0;
  int visible = 0;
  for (const Eigen::Vector3d& corner : corners_in_board) {
    const std::optional<Eigen::Vector2d> pixel = Project(intrinsics, camera_from_board * corner);
    if (!pixel) continue;
    if (pixel->x() >= border_px && pixel->y() >= border_px &&
        pixel->x() <= intrinsics.width - 1 - border_px && pixel->y() <= intrinsics.height - 1 - border_px) {
      ++visible;
    }
  }
  return visible;
}

StatusOr<std::vector<Rigid3d>> GenerateBoardPoses(const std::vector<BoardRenderCamera>& cameras,
                                                  const std::vector<Eigen::Vector3d>& corners_in_board,
                                                  int num_views,
                                                  const BoardMotionOptions& options) {
  options.Check();
  THROW_CHECK(!cameras.empty(), "no cameras");
  THROW_CHECK(!corners_in_board.empty(), "no board corners");
  THROW_CHECK_GE(num_views, 0, "num_views must be >= 0");
  if (options.min_cameras > static_cast<int>(cameras.size())) {
    return FailedPreconditionError("min_cameras " + std::to_string(options.min_cameras) + " exceeds the " +
                                   std::to_string(cameras.size()) + " cameras");
  }
  internal::SimRandom rng(internal::SubstreamSeed(options.random_seed, kStreamBoardPose));
  Eigen::Vector3d up = Eigen::Vector3d::Zero();
  for (const BoardRenderCamera& camera : cameras) up -= camera.world_from_camera.RotationMatrix().col(1);
  THROW_CHECK(up.norm() > 1e-6, "the cameras have no common up direction");
  up.normalize();
  Eigen::Vector3d corner_mean = Eigen::Vector3d::Zero();
  for (const Eigen::Vector3d& corner : corners_in_board) corner_mean += corner;
  corner_mean /= static_cast<double>(corners_in_board.size());
  std::vector<std::pair<int, int>> pairs;
  for (int i = 0; i < static_cast<int>(cameras.size()); ++i) {
    for (int j = i + 1; j < static_cast<int>(cameras.size()); ++j) pairs.emplace_back(i, j);
  }
  if (pairs.empty()) pairs.emplace_back(0, 0);
  const int needed_corners =
      std::max(1, static_cast<int>(std::ceil(options.min_visible_fraction * corners_in_board.size() - 1e-9)));
  const double max_obliquity_cos = std::cos(options.max_obliquity_deg * M_PI / 180.0);

  auto sees = [&](int index, const Rigid3d& world_from_board) {
    const BoardRenderCamera& camera = cameras[index];
    const Rigid3d camera_from_board = camera.world_from_camera.Inverse() * world_from_board;
    const Eigen::Vector3d centre = world_from_board * corner_mean;
    const Eigen::Vector3d to_camera = (camera.world_from_camera.translation_mm - centre).normalized();
    const Eigen::Vector3d normal = -world_from_board.RotationMatrix().col(2);  // printed side
    if (normal.dot(to_camera) < max_obliquity_cos) return false;
    return CountVisibleCorners(camera.intrinsics, camera_from_board, corners_in_board) >= needed_corners;
  };

  std::vector<Rigid3d> poses;
  for (int view = 0; view < num_views; ++view) {
    const auto [first, second] = pairs[view % pairs.size()];
    bool placed = false;
    for (int attempt = 0; attempt < options.max_attempts_per_view && !placed; ++attempt) {
      const Eigen::Vector3d centre =
          options.centre_in_world + Eigen::Vector3d(rng.Uniform(-1, 1) * options.position_spread_mm.x(),
                                                    rng.Uniform(-1, 1) * options.position_spread_mm.y(),
                                                    rng.Uniform(-1, 1) * options.position_spread_mm.z());
      const Eigen::Vector3d to_first =
          (cameras[first].world_from_camera.translation_mm - centre).normalized();
      const Eigen::Vector3d to_second =
          (cameras[second].world_from_camera.translation_mm - centre).normalized();
      Eigen::Vector3d normal = to_first + to_second;
      if (normal.norm() < 1e-6) continue;
      normal.normalize();
      // Tilt about a random axis perpendicular to the normal.
      Eigen::Vector3d axis = Eigen::Vector3d(rng.Normal(), rng.Normal(), rng.Normal());
      axis -= axis.dot(normal) * normal;
      if (axis.norm() > 1e-9) {
        const double tilt = rng.Uniform(0.0, options.max_tilt_deg) * M_PI / 180.0;
        normal = Eigen::AngleAxisd(tilt, axis.normalized()) * normal;
      }
      Eigen::Vector3d x_axis = up.cross(normal);
      if (x_axis.norm() < 1e-6) continue;
      x_axis.normalize();
      const Eigen::Vector3d z_axis = -normal;
      const Eigen::Vector3d y_axis = z_axis.cross(x_axis);
      Eigen::Matrix3d rotation;
      rotation.col(0) = x_axis;
      rotation.col(1) = y_axis;
      rotation.col(2) = z_axis;
      const double roll = rng.Uniform(-options.max_roll_deg, options.max_roll_deg) * M_PI / 180.0;
      rotation = rotation * Eigen::AngleAxisd(roll, Eigen::Vector3d::UnitZ()).toRotationMatrix();
      const Rigid3d world_from_board = Rigid3d::FromRotationMatrix(rotation, centre - rotation * corner_mean);
      if (!sees(first, world_from_board) || !sees(second, world_from_board)) continue;
      int seen = 0;
      for (int i = 0; i < static_cast<int>(cameras.size()); ++i) seen += sees(i, world_from_board) ? 1 : 0;
      if (seen < options.min_cameras) continue;
      poses.push_back(world_from_board);
      placed = true;
    }
    if (!placed) {
      return FailedPreconditionError(
          "no board pose seen by cameras " + cameras[first].name + " and " + cameras[second].name + " (and " +
          std::to_string(options.min_cameras) + " cameras in all) after " +
          std::to_string(options.max_attempts_per_view) +
          " attempts; move the centre, enlarge the spread or relax the visibility");
    }
  }
  return poses;
}

}  // namespace kinmocap
