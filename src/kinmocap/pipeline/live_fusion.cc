#include "kinmocap/pipeline/live_fusion.h"

#include "kinmocap/filter/temporal_filter.h"
#include "kinmocap/fusion/paper_fusion.h"
#include "kinmocap/pipeline/fuse_stages.h"
#include "kinmocap/util/check.h"

#include <optional>
#include <utility>

namespace kinmocap {

FuseSessionOptions LiveFuseOptions() {
  FuseSessionOptions options;
  options.fusion.method = FusionMethod::kKinmocap;
  options.causal_filter = true;
  options.filter = LiveFusedStreamFilterOptions();
  return options;
}

struct LiveFusion::Impl {
  FuseSessionOptions options;
  std::vector<DeviceJointMap> maps;
  std::vector<Rigid3d> transforms;
  std::optional<CameraIntrinsics> intrinsics;
  std::unique_ptr<RobustFuser> fuser;      // kKinmocap
  std::unique_ptr<TemporalFilter> filter;  // kKinmocap
  FusionStats paper_stats;
  std::vector<BodyFrame> corrected;
  std::vector<const BodyFrame*> corrected_pointers;  // into `corrected`, nullptr where missing
  Output output;
};

LiveFusion::LiveFusion(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}
LiveFusion::~LiveFusion() = default;

StatusOr<std::unique_ptr<LiveFusion>> LiveFusion::Create(const std::vector<DeviceInfo>& devices,
                                                         const RigCalibration& rig,
                                                         const FuseSessionOptions& options) {
  options.Check();
  if (!options.causal_filter)
    return InvalidArgumentError("a live stream needs the causal filter (causal_filter)");
  if (devices.empty()) return InvalidArgumentError("no devices to fuse");
  if (devices.size() > static_cast<std::size_t>(kMaxDevices)) {
    return InvalidArgumentError("at most " + std::to_string(kMaxDevices) + " devices can be fused");
  }
  auto impl = std::make_unique<Impl>();
  impl->options = options;
  std::vector<const DeviceInfo*> infos;
  for (const DeviceInfo& info : devices) infos.push_back(&info);
  KINMOCAP_ASSIGN_OR_RETURN(impl->maps, DeviceJointMaps(rig, infos));
  for (const DeviceJointMap& map : impl->maps)
    impl->transforms.push_back(map.master_color_from_device_depth());
  impl->intrinsics = MasterColorIntrinsics(infos[0], rig);
  if (impl->intrinsics && options.zero_distortion) impl->intrinsics = impl->intrinsics->WithoutDistortion();
  if (options.fusion.method == FusionMethod::kKinmocap) {
    std::vector<DeviceGeometry> geometry;
    for (std::size_t d = 0; d < devices.size(); ++d)
      geometry.push_back({impl->transforms[d], devices[d].depth_mode});
    impl->fuser = std::make_unique<RobustFuser>(std::move(geometry), options.robust);
    impl->filter = std::make_unique<TemporalFilter>(options.filter);
  }
  impl->corrected.resize(devices.size());
  impl->corrected_pointers.assign(devices.size(), nullptr);
  return std::unique_ptr<LiveFusion>(new LiveFusion(std::move(impl)));
}

const LiveFusion::Output& LiveFusion::Fuse(std::int64_t timestamp_us,
                                           const std::vector<const BodyFrame*>& frames) {
  Impl& s = *impl_;
  THROW_CHECK(frames.size() == s.maps.size(), "LiveFusion::Fuse: one frame slot per device");
  std::vector<const BodyFrame*>& corrected = s.corrected_pointers;
  for (std::size_t d = 0; d < frames.size(); ++d) {
    corrected[d] = nullptr;
    if (frames[d] == nullptr) continue;
    s.corrected[d] = *frames[d];
    s.corrected[d].device_index = static_cast<int>(d);
    s.maps[d].CorrectFrame(&s.corrected[d]);
    corrected[d] = &s.corrected[d];
  }
  const std::chrono::microseconds timestamp(timestamp_us);
  if (s.fuser) {
    s.output.fused = s.filter->Process(s.fuser->Fuse(corrected, timestamp));
  } else {
    s.output.fused = kinmocap::Fuse(corrected, s.transforms, timestamp, s.options.fusion, &s.paper_stats);
  }
  AnglesAndProjections(s.output.fused, s.intrinsics, &s.output.angles, &s.output.projections);
  ++sets_;
  return s.output;
}

const std::vector<DeviceJointMap>& LiveFusion::maps() const { return impl_->maps; }
const std::vector<Rigid3d>& LiveFusion::transforms() const { return impl_->transforms; }
const std::vector<const BodyFrame*>& LiveFusion::corrected_frames() const {
  return impl_->corrected_pointers;
}

const RobustFusionStats& LiveFusion::robust_stats() const {
  static const RobustFusionStats kNone;
  return impl_->fuser ? impl_->fuser->stats() : kNone;
}

const TemporalFilterSummary& LiveFusion::filter_summary() const {
  static const TemporalFilterSummary kNone;
  return impl_->filter ? impl_->filter->summary() : kNone;
}

}  // namespace kinmocap
