#include "kinmocap/sim/simulator.h"

#include "kinmocap/camera/projection.h"
#include "kinmocap/sim/random.h"
#include "kinmocap/util/check.h"

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <random>

namespace kinmocap {
namespace {

constexpr double kRadToDeg = 180.0 / M_PI;

// Per device, per person, per joint noise state.
struct JointNoiseState {
  Eigen::Vector3d visible_z = Eigen::Vector3d::Zero();   // unit-variance OU: lateral u, lateral v, along ray
  Eigen::Vector3d occluded_z = Eigen::Vector3d::Zero();  // unit-variance OU, device axes
  double occlusion_weight = 0.0;                         // 0 = visible error only, 1 = fully predicted
  Eigen::Vector3d joint_bias_mm = Eigen::Vector3d::Zero();     // constant, device axes
  Eigen::Vector3d occluded_bias_mm = Eigen::Vector3d::Zero();  // constant, device axes
  // Skeleton model, for the bone from this joint's parent to it (unused for the pelvis):
  Eigen::Matrix3d bone_bias = Eigen::Matrix3d::Identity();  // constant rotation of its direction, device axes
  Eigen::Vector3d bone_z = Eigen::Vector3d::Zero();         // unit-variance OU rotation vector
};

struct PersonTrackState {
  bool has_id = false;
  std::uint32_t id = kInvalidBodyId;
  int lost_frames = 0;
  bool swapped = false;
  double bone_scale = 1.0;                           // skeleton model: all bone lengths (constant) ...
  double scale_z = 0.0;                              // ... and a unit-variance OU factor
  Eigen::Vector3d body_z = Eigen::Vector3d::Zero();  // unit-variance OU shared by all joints
  std::array<JointNoiseState, kNumJoints> joints;
};

struct DeviceState {
  internal::SimRandom jitter_rng;
  internal::SimRandom drop_rng;
  internal::SimRandom noise_rng;
  internal::SimRandom skeleton_noise_rng;
  double surface_bias_mm = 0.0;  // joints reported this far towards the camera along the ray
  double depth_offset_mm = 0.0;  // systematic depth error: offset ...
  double depth_scale = 0.0;      // ... and scale
  std::uint32_t next_id = 1;
  std::vector<PersonTrackState> people;
  double last_t_s = 0.0;
  bool started = false;

  explicit DeviceState(std::uint64_t seed, int device)
      : jitter_rng(internal::SubstreamSeed(seed, internal::kStreamJitter, device)),
        drop_rng(internal::SubstreamSeed(seed, internal::kStreamDrops, device)),
        noise_rng(internal::SubstreamSeed(seed, internal::kStreamNoise, device)),
        skeleton_noise_rng(internal::SubstreamSeed(seed, internal::kStreamSkeletonNoise, device)) {}
};

// Bones of the fitted trunk (ending at these joints): stiffer in the skeleton model.
bool IsTrunkBone(JointId child) {
  switch (child) {
    case JointId::kSpineNavel:
    case JointId::kSpineChest:
    case JointId::kNeck:
    case JointId::kClavicleLeft:
    case JointId::kClavicleRight:
    case JointId::kHipLeft:
    case JointId::kHipRight:
      return true;
    default:
      return false;
  }
}

Eigen::Vector3d NormalVector3(internal::SimRandom& rng) {
  const double x = rng.Normal();
  const double y = rng.Normal();
  const double z = rng.Normal();
  return Eigen::Vector3d(x, y, z);
}

Eigen::Vector3d RandomUnitVector(internal::SimRandom& rng) {
  for (;;) {
    const Eigen::Vector3d v = NormalVector3(rng);
    const double n = v.norm();
    if (n > 1e-9) return v / n;
  }
}

std::uint64_t ResolveSeed(std::int64_t seed) {
  if (seed >= 0) return static_cast<std::uint64_t>(seed);
  std::random_device device;
  return (static_cast<std::uint64_t>(device()) << 32) ^ device();
}

bool InWindow(double t_s, double start_s, double end_s) { return t_s >= start_s && t_s < end_s; }

// Device timestamp (µs, device clock) of a physical capture at `t_us` after simulation start.
std::int64_t DeviceTimestampUs(const RigOptions& rig, const SimulatedDevice& device, double t_us) {
  return rig.device_clock_start_us + std::llround(t_us * (1.0 + device.clock_drift_ppm * 1e-6)) +
         device.clock_offset_us;
}

// Orthonormal lateral axes (u, v) for a viewing ray direction r (device frame).
void RayBasis(const Eigen::Vector3d& r, Eigen::Vector3d* u, Eigen::Vector3d* v) {
  Eigen::Vector3d a = r.cross(Eigen::Vector3d::UnitY());
  if (a.squaredNorm() < 1e-12) a = r.cross(Eigen::Vector3d::UnitX());
  *u = a.normalized();
  *v = r.cross(*u);
}

bool PanelHides(const OccluderOptions& panel, const Eigen::Vector3d& joint_in_device) {
  const double plane_z = panel.center_in_device_mm.z();
  if (joint_in_device.z() <= plane_z) return false;  // the joint is in front of the panel
  const double t = plane_z / joint_in_device.z();
  const double x = joint_in_device.x() * t - panel.center_in_device_mm.x();
  const double y = joint_in_device.y() * t - panel.center_in_device_mm.y();
  return std::abs(x) <= 0.5 * panel.width_mm && std::abs(y) <= 0.5 * panel.height_mm;
}

class Simulation {
 public:
  explicit Simulation(const SimulatorOptions& options)
      : options_(options), seed_(ResolveSeed(options.seed)), devices_(BuildRig(options.rig, seed_)) {
    for (const PersonOptions& person : options_.people) people_.emplace_back(person);
    num_frames_ = static_cast<int>(std::floor(options_.duration_s * options_.rig.fps + 1e-9));
    InitDeviceStates();
  }

  SimulationResult Run(const std::function<void(double)>& progress) {
    SimulationResult result;
    InitOutputs(result);
    const int num_devices = static_cast<int>(devices_.size());
    const int num_people = static_cast<int>(people_.size());
    const int progress_step = std::max(1, num_frames_ / 100);
    std::vector<JointPositions> joints_in_world(num_people);
    std::vector<std::vector<Capsule>> capsules(num_people);

    for (int k = 0; k < num_frames_; ++k) {
      TruthSample& sample = result.truth.samples[k];
      sample.frame_index = k;
      sample.devices.resize(num_devices);
      const std::int64_t nominal_us = CaptureTimeUs(k, options_.rig.fps);
      // Effect windows are evaluated at the capture's nominal time (the same for every device), so a
      // capture belongs to a window exactly when it belongs to the phase with the same bounds.
      const double nominal_s = static_cast<double>(nominal_us) * 1e-6;
      for (int c = 0; c < num_devices; ++c) {
        const SimulatedDevice& device = devices_[c];
        DeviceState& state = states_[c];
        const double jitter_us = options_.rig.timestamp_jitter_us * state.jitter_rng.Normal();
        const double t_us = static_cast<double>(nominal_us + device.capture_delay_us) + jitter_us;
        const double t_s = t_us * 1e-6;
        const std::chrono::microseconds timestamp(DeviceTimestampUs(options_.rig, device, t_us));
        const bool dropped = options_.effects.frame_drops.enabled &&
                             state.drop_rng.Bernoulli(options_.effects.frame_drops.probability);

        for (int p = 0; p < num_people; ++p) {
          joints_in_world[p] = people_[p].JointsAt(t_s);
          capsules[p] = people_[p].body().Capsules(joints_in_world[p]);
        }
        if (c == 0) {
          sample.master_timestamp = timestamp;
          sample.joints_in_world_mm = joints_in_world;
        }

        DeviceFrameLabel& label = sample.devices[c];
        label.device_timestamp = timestamp;
        label.dropped = dropped;
        label.strong_light = StrongLightActive(c, nominal_s);
        active_panels_.clear();
        for (const OccluderOptions& panel : options_.effects.occluders) {
          if (panel.device == c && InWindow(nominal_s, panel.start_s, panel.end_s)) {
            active_panels_.push_back(&panel);
          }
        }
        label.scene_occluder = !active_panels_.empty();
        label.people.resize(num_people);

        BodyFrame frame;
        frame.device_index = c;
        frame.device_timestamp = timestamp;
        const double dt_s = state.started ? std::max(t_s - state.last_t_s, 1e-6) : 0.0;
        for (int p = 0; p < num_people; ++p) {
          std::optional<Body> body =
              Observe(c, p, dt_s, dropped, label.strong_light, joints_in_world, capsules, &label.people[p]);
          if (body && !dropped) frame.bodies.push_back(std::move(*body));
        }
        state.started = true;
        state.last_t_s = t_s;
        if (!dropped) {
          std::sort(frame.bodies.begin(), frame.bodies.end(), [](const Body& a, const Body& b) {
            return a.id < b.id;
          });
          result.streams[c].frames.push_back(std::move(frame));
        }
      }
      if (progress && (k % progress_step == 0)) progress(static_cast<double>(k) / num_frames_);
    }
    if (progress) progress(1.0);
    return result;
  }

 private:
  void InitDeviceStates() {
    for (int j = 1; j < kNumJoints; ++j) {
      THROW_CHECK(Index(*JointParent(JointFromIndex(j))) < j, "the skeleton model needs parents first");
    }
    const SimulatorNoiseOptions& noise = options_.noise;
    for (int c = 0; c < static_cast<int>(devices_.size()); ++c) {
      DeviceState& state = states_.emplace_back(seed_, c);
      internal::SimRandom bias_rng(internal::SubstreamSeed(seed_, internal::kStreamDeviceBias, c));
      state.depth_offset_mm = bias_rng.Uniform(-1.0, 1.0) * noise.systematic_depth_offset_mm;
      state.depth_scale = bias_rng.Uniform(-1.0, 1.0) * noise.systematic_depth_scale;
      state.surface_bias_mm =
          noise.surface_bias_mm + bias_rng.Uniform(-1.0, 1.0) * noise.surface_bias_spread_mm;
      state.people.resize(people_.size());
      for (int p = 0; p < static_cast<int>(people_.size()); ++p) {
        PersonTrackState& person = state.people[p];
        internal::SimRandom rng(internal::SubstreamSeed(seed_, internal::kStreamBias, c, p));
        for (JointNoiseState& joint : person.joints) {
          // Stationary start of the OU processes.
          joint.visible_z = NormalVector3(rng);
          joint.occluded_z = NormalVector3(rng);
          joint.joint_bias_mm = NormalVector3(rng) * noise.per_joint_bias_std_mm;
          joint.occluded_bias_mm = RandomUnitVector(rng) * noise.occluded_bias_mm;
        }
        internal::SimRandom skeleton_rng(internal::SubstreamSeed(seed_, internal::kStreamSkeletonBias, c, p));
        person.bone_scale = 1.0 + skeleton_rng.Uniform(-1.0, 1.0) * noise.bone_scale_range;
        person.body_z = NormalVector3(skeleton_rng);
        person.scale_z = skeleton_rng.Normal();
        const double bias_std_rad = noise.bone_direction_bias_std_deg / kRadToDeg;
        for (int j = 0; j < kNumJoints; ++j) {
          JointNoiseState& joint = person.joints[j];
          const Eigen::Vector3d axis = RandomUnitVector(skeleton_rng);
          const double std_rad =
              bias_std_rad * (IsTrunkBone(JointFromIndex(j)) ? noise.trunk_direction_factor : 1.0);
          joint.bone_bias = Eigen::AngleAxisd(skeleton_rng.Normal() * std_rad, axis).toRotationMatrix();
          joint.bone_z = NormalVector3(skeleton_rng);
        }
      }
    }
  }

  void InitOutputs(SimulationResult& result) const {
    result.streams.resize(devices_.size());
    GroundTruth& truth = result.truth;
    truth.seed = seed_;
    truth.fps = options_.rig.fps;
    const Rigid3d master_from_world = devices_[0].world_from_device_depth.Inverse();
    for (size_t c = 0; c < devices_.size(); ++c) {
      DeviceStream& stream = result.streams[c];
      stream.info = devices_[c].info;
      stream.info.notes.push_back("simulated by kinmocap sim, seed " + std::to_string(seed_));
      stream.frames.reserve(num_frames_);
      DeviceGroundTruth& device = truth.devices.emplace_back();
      device.serial = devices_[c].info.serial;
      device.role = devices_[c].info.role;
      device.world_from_device_depth = devices_[c].world_from_device_depth;
      device.master_depth_from_device_depth = master_from_world * devices_[c].world_from_device_depth;
      if (options_.noise.enabled) {
        device.depth_offset_mm = -states_[c].surface_bias_mm + states_[c].depth_offset_mm;
        device.depth_scale = states_[c].depth_scale;
      }
    }
    truth.master_color_from_master_depth = devices_[0].info.calibration->color_from_depth;
    // Phase bounds on the master clock, half a frame before the bound's nominal capture: capture k
    // (timestamp within a few µs of its nominal time) is in the phase containing its nominal time.
    const SimulatedDevice& master = devices_[0];
    const double half_frame_us = 0.5e6 / options_.rig.fps;
    auto master_clock = [&](double t_s) {
      return std::chrono::microseconds(DeviceTimestampUs(
          options_.rig, master, t_s * 1e6 - half_frame_us + static_cast<double>(master.capture_delay_us)));
    };
    for (const PhaseOptions& phase : options_.phases) {
      PhaseGroundTruth& out = truth.phases.emplace_back();
      out.name = phase.name;
      out.start = master_clock(phase.start_s);
      out.end = master_clock(phase.end_s);
    }
    for (size_t p = 0; p < people_.size(); ++p) {
      PersonGroundTruth& person = truth.people.emplace_back();
      person.motion = std::string(MotionTypeName(options_.people[p].motion.type));
      person.height_mm = people_[p].body().stature_mm();
    }
    truth.samples.resize(num_frames_);
  }

  bool StrongLightActive(int device, double t_s) const {
    for (const StrongLightOptions& s : options_.effects.strong_light) {
      if (s.device == device && InWindow(t_s, s.start_s, s.end_s)) return true;
    }
    return false;
  }

  // Observes person p on device c (dt_s after its previous capture); fills the label; returns the
  // reported body, if tracked.
  std::optional<Body> Observe(int c,
                              int p,
                              double dt_s,
                              bool dropped,
                              bool strong_light,
                              const std::vector<JointPositions>& joints_in_world,
                              const std::vector<std::vector<Capsule>>& capsules,
                              PersonFrameLabel* label) {
    const SimulatedDevice& device = devices_[c];
    DeviceState& state = states_[c];
    PersonTrackState& track = state.people[p];
    const EffectsOptions& effects = options_.effects;
    const SimulatorNoiseOptions& noise = options_.noise;
    const Rigid3d& world_from_device = device.world_from_device_depth;
    const Eigen::Matrix3d device_from_world_rotation =
        world_from_device.rotation.conjugate().toRotationMatrix();
    const Eigen::Vector3d camera_in_world = world_from_device.translation_mm;
    const JointPositions& truth_world = joints_in_world[p];

    // Visibility.
    std::array<Eigen::Vector3d, kNumJoints> truth_device;
    std::uint32_t out_of_view = 0;
    std::uint32_t self_occluded = 0;
    std::uint32_t scene_occluded = 0;
    for (int j = 0; j < kNumJoints; ++j) {
      const Eigen::Vector3d& joint_world = truth_world[j];
      const Eigen::Vector3d joint_device = device_from_world_rotation * (joint_world - camera_in_world);
      truth_device[j] = joint_device;
      const std::uint32_t bit = 1u << j;
      if (effects.field_of_view) {
        bool in_view =
            joint_device.z() >= device.depth_range.min_mm && joint_device.z() <= device.depth_range.max_mm;
        if (in_view) {
          const std::optional<Eigen::Vector2d> pixel = Project(device.depth_intrinsics, joint_device);
          in_view = pixel.has_value() && IsInImage(device.depth_intrinsics, *pixel);
        }
        if (!in_view) out_of_view |= bit;
      }
      if (effects.self_occlusion) {
        bool hidden = false;
        for (size_t q = 0; q < capsules.size() && !hidden; ++q) {
          const bool own_body = q == static_cast<size_t>(p);
          for (const Capsule& capsule : capsules[q]) {
            if (own_body && (capsule.owned_joints & bit)) continue;
            if (CapsuleContains(capsule, joint_world)) continue;  // estimated from this segment's own surface
            if (SegmentHitsCapsule(camera_in_world, joint_world, capsule)) {
              hidden = true;
              break;
            }
          }
        }
        if (hidden) self_occluded |= bit;
      }
      for (const OccluderOptions* panel : active_panels_) {
        if (PanelHides(*panel, joint_device)) {
          scene_occluded |= bit;
          break;
        }
      }
    }

    std::array<Confidence, kNumJoints> confidence;
    int medium = 0;
    for (int j = 0; j < kNumJoints; ++j) {
      const std::uint32_t bit = 1u << j;
      if (out_of_view & bit) {
        confidence[j] = Confidence::kNone;
      } else if ((self_occluded | scene_occluded) & bit) {
        confidence[j] = Confidence::kLow;
      } else {
        confidence[j] = Confidence::kMedium;
        ++medium;
      }
    }
    const bool pelvis_in_view = (out_of_view & (1u << Index(JointId::kPelvis))) == 0;
    const bool detected = pelvis_in_view && medium >= effects.min_visible_joints;

    // Facing angle and the left/right swap state (hysteresis).
    const Eigen::Vector3d facing = FacingDirection(truth_world);
    Eigen::Vector3d to_device = camera_in_world - truth_world[Index(JointId::kPelvis)];
    to_device.z() = 0.0;
    double facing_deg = 0.0;
    if (to_device.squaredNorm() > 1e-9) {
      facing_deg = std::acos(std::clamp(facing.dot(to_device.normalized()), -1.0, 1.0)) * kRadToDeg;
    }
    if (effects.left_right_swap.enabled) {
      if (!track.swapped && facing_deg > effects.left_right_swap.enter_deg) track.swapped = true;
      if (track.swapped && facing_deg < effects.left_right_swap.exit_deg) track.swapped = false;
    } else {
      track.swapped = false;
    }

    // Noise processes advance with physical time, whether or not the frame is dropped or tracked.
    const double a_visible = dt_s > 0.0 ? std::exp(-dt_s / noise.correlation_time_s) : 1.0;
    const double b_visible = std::sqrt(std::max(0.0, 1.0 - a_visible * a_visible));
    const double a_occluded = dt_s > 0.0 ? std::exp(-dt_s / noise.occluded_correlation_time_s) : 1.0;
    const double b_occluded = std::sqrt(std::max(0.0, 1.0 - a_occluded * a_occluded));
    const double a_bone = dt_s > 0.0 ? std::exp(-dt_s / noise.bone_direction_correlation_time_s) : 1.0;
    const double b_bone = std::sqrt(std::max(0.0, 1.0 - a_bone * a_bone));
    const double blend = dt_s > 0.0 ? 1.0 - std::exp(-dt_s / noise.occlusion_blend_time_s) : 1.0;
    const double a_scale = dt_s > 0.0 ? std::exp(-dt_s / noise.bone_scale_correlation_time_s) : 1.0;
    const double b_scale = std::sqrt(std::max(0.0, 1.0 - a_scale * a_scale));
    // The skeleton-model and shared-noise processes draw from their own stream, only when one of them is
    // used (the independent-joint defaults skip ~100 normal draws per body and frame).
    const bool skeleton_errors = noise.enabled && noise.HasSkeletonErrors();
    if (skeleton_errors || (noise.enabled && noise.body_noise_fraction > 0.0)) {
      track.scale_z = a_scale * track.scale_z + b_scale * state.skeleton_noise_rng.Normal();
      track.body_z = a_visible * track.body_z + b_visible * NormalVector3(state.skeleton_noise_rng);
      for (JointNoiseState& n : track.joints) {
        n.bone_z = a_bone * n.bone_z + b_bone * NormalVector3(state.skeleton_noise_rng);
      }
    }

    // The skeleton the tracker fits: rebuilt down the kinematic tree (SDK order has every parent before
    // its children) with this device's bone scale and bone direction errors.
    std::array<Eigen::Vector3d, kNumJoints> model_device = truth_device;
    if (skeleton_errors) {
      const double noise_std_rad = noise.bone_direction_noise_std_deg / kRadToDeg;
      const double scale = track.bone_scale * (1.0 + noise.bone_scale_noise_std * track.scale_z);
      for (int j = 1; j < kNumJoints; ++j) {
        const int parent = Index(*JointParent(JointFromIndex(j)));
        const JointNoiseState& n = track.joints[j];
        const double factor = IsTrunkBone(JointFromIndex(j)) ? noise.trunk_direction_factor : 1.0;
        const Eigen::Vector3d rotation_vector = (factor * noise_std_rad) * n.bone_z;
        const double angle = rotation_vector.norm();
        Eigen::Vector3d bone = n.bone_bias * (truth_device[j] - truth_device[parent]);
        if (angle > 1e-12) bone = Eigen::AngleAxisd(angle, rotation_vector / angle) * bone;
        model_device[j] = model_device[parent] + scale * bone;
      }
    }

    const double shared = std::sqrt(noise.body_noise_fraction);
    const double own = std::sqrt(1.0 - noise.body_noise_fraction);
    std::array<Eigen::Vector3f, kNumJoints> observed;
    for (int j = 0; j < kNumJoints; ++j) {
      JointNoiseState& n = track.joints[j];
      const std::uint32_t bit = 1u << j;
      const bool predicted = ((out_of_view | self_occluded | scene_occluded) & bit) != 0;
      if (noise.enabled) {
        n.visible_z = a_visible * n.visible_z + b_visible * NormalVector3(state.noise_rng);
        n.occluded_z = a_occluded * n.occluded_z + b_occluded * NormalVector3(state.noise_rng);
      }
      n.occlusion_weight += ((predicted ? 1.0 : 0.0) - n.occlusion_weight) * blend;
      Eigen::Vector3d error = Eigen::Vector3d::Zero();
      const Eigen::Vector3d& p_device = model_device[j];
      const double distance_mm = p_device.norm();
      if (noise.enabled && distance_mm > 1e-6) {
        const Eigen::Vector3d ray = p_device / distance_mm;
        Eigen::Vector3d u, v;
        RayBasis(ray, &u, &v);
        double lateral_std = noise.base_std_mm + noise.std_per_m_mm * distance_mm * 1e-3;
        if (strong_light) {
          lateral_std = std::sqrt(lateral_std * lateral_std +
                                  noise.strong_light_extra_std_mm * noise.strong_light_extra_std_mm);
        }
        const double axial_std = lateral_std * noise.axial_std_factor;
        const Eigen::Vector3d z = shared * track.body_z + own * n.visible_z;
        error = lateral_std * (z.x() * u + z.y() * v) + axial_std * z.z() * ray;
        const double ray_bias =
            -state.surface_bias_mm + state.depth_offset_mm + state.depth_scale * distance_mm;
        error += ray_bias * ray + n.joint_bias_mm;
        const double factor = (out_of_view & bit) ? noise.out_of_view_error_factor : 1.0;
        error += n.occlusion_weight * factor * (noise.occluded_std_mm * n.occluded_z + n.occluded_bias_mm);
      }
      observed[j] = (p_device + error).cast<float>();
    }

    label->out_of_view_mask = out_of_view;
    label->self_occluded_mask = self_occluded;
    label->scene_occluded_mask = scene_occluded;
    label->facing_angle_deg = facing_deg;
    label->swapped = track.swapped;

    // Tracker ids: the tracker sees nothing of a dropped capture.
    if (!dropped) {
      if (detected) {
        const bool new_id = !track.has_id || (effects.id_changes.enabled &&
                                              track.lost_frames >= effects.id_changes.min_lost_frames);
        if (new_id) {
          track.id = state.next_id++;
          track.has_id = true;
        }
        track.lost_frames = 0;
      } else {
        ++track.lost_frames;
      }
    }
    label->tracked = detected && !dropped;
    label->body_id = label->tracked ? track.id : kInvalidBodyId;
    if (!detected) return std::nullopt;

    Body body;
    body.id = track.id;
    for (int j = 0; j < kNumJoints; ++j) {
      body.joints[j].position_mm = observed[j];
      body.joints[j].confidence = confidence[j];
    }
    if (track.swapped) {
      if (effects.left_right_swap.face_towards_camera) {
        // Reflect the face through the head's coronal plane (through the ears' midpoint, normal to the
        // horizontal facing; device frame): the nose and eyes move to the camera's side, the ears stay.
        const Eigen::Vector3f normal = (device_from_world_rotation * facing).cast<float>().normalized();
        const Eigen::Vector3f head =
            0.5f * (body.joint(JointId::kEarLeft).position_mm + body.joint(JointId::kEarRight).position_mm);
        for (JointId j :
             {JointId::kNose, JointId::kEyeLeft, JointId::kEyeRight, JointId::kEarLeft, JointId::kEarRight}) {
          Eigen::Vector3f& face = body.joint(j).position_mm;
          face -= 2.0f * (face - head).dot(normal) * normal;
        }
      }
      body = MirrorSwapBody(body);
    }
    std::array<Eigen::Vector3f, kNumJoints> positions;
    for (int j = 0; j < kNumJoints; ++j) positions[j] = body.joints[j].position_mm;
    const std::array<Eigen::Quaternionf, kNumJoints> orientations = JointOrientations(positions);
    for (int j = 0; j < kNumJoints; ++j) body.joints[j].orientation = orientations[j];
    return body;
  }

  const SimulatorOptions& options_;
  std::uint64_t seed_;
  std::vector<SimulatedDevice> devices_;
  std::vector<PersonMotion> people_;
  std::vector<DeviceState> states_;
  std::vector<const OccluderOptions*> active_panels_;
  int num_frames_ = 0;
};

SimulatorOptions BasePreset() {
  SimulatorOptions options;
  options.rig = RigOptions{};
  options.people = {PersonOptions{}};
  options.duration_s = 60.0;
  options.phases = {{"normal", 0.0, 60.0}};
  return options;
}

}  // namespace

void PhaseOptions::Check() const {
  THROW_CHECK(!name.empty(), "phase name must not be empty");
  THROW_CHECK_GE(start_s, 0.0, "phase start_s");
  THROW_CHECK_GT(end_s, start_s, "phase end_s must be after start_s");
}

void SimulatorOptions::Check() const {
  rig.Check();
  THROW_CHECK_GE(static_cast<int>(people.size()), 1, "at least one person");
  THROW_CHECK_LE(static_cast<int>(people.size()), 8, "at most 8 people");
  for (const PersonOptions& person : people) person.Check();
  THROW_CHECK_GT(duration_s, 0.0, "duration_s must be positive");
  THROW_CHECK_LE(duration_s, 3600.0, "duration_s (at most an hour)");
  THROW_CHECK_GE(duration_s * rig.fps, 1.0, "duration_s must cover at least one capture");
  for (const PhaseOptions& phase : phases) phase.Check();
  effects.Check(rig.num_devices);
  noise.Check();
  THROW_CHECK_GE(seed, -1, "seed must be >= 0 (or -1 for a random seed)");
}

std::int64_t CaptureTimeUs(std::int64_t frame_index, double fps) {
  return std::llround(static_cast<double>(frame_index) * 1e6 / fps);
}

SimulationResult Simulate(const SimulatorOptions& options,
                          const std::function<void(double fraction)>& progress) {
  options.Check();
  Simulation simulation(options);
  return simulation.Run(progress);
}

SimulatorOptions DefaultPreset() {
  SimulatorOptions options = BasePreset();
  // One person at the centre facing the master, raising the arms (forward, then sideways) every 6 s.
  options.people[0].motion.type = MotionType::kArmRaises;
  options.people[0].motion.period_s = 6.0;
  options.phases = {{"normal", 0.0, 15.0},
                    {"sub1_occluded", 15.0, 30.0},
                    {"sub2_occluded", 30.0, 45.0},
                    {"master_strong_light", 45.0, 60.0}};
  OccluderOptions sub1;
  sub1.device = 1;
  sub1.start_s = 15.0;
  sub1.end_s = 30.0;
  OccluderOptions sub2 = sub1;
  sub2.device = 2;
  sub2.start_s = 30.0;
  sub2.end_s = 45.0;
  options.effects.occluders = {sub1, sub2};
  StrongLightOptions light;
  light.device = 0;
  light.start_s = 45.0;
  light.end_s = 60.0;
  options.effects.strong_light = {light};
  return options;
}

SimulatorOptions CalibrationWalkPreset() {
  SimulatorOptions options = BasePreset();
  MotionOptions& motion = options.people[0].motion;
  motion.type = MotionType::kWalkCircle;
  motion.walk_radius_mm = 1000.0;
  motion.walk_speed_mm_per_s = 800.0;
  options.duration_s = 30.0;
  options.phases = {{"calibration_walk", 0.0, 30.0}};
  return options;
}

std::vector<std::string> PresetNames() {
  return {"default",
          "calibration_walk",
          "turning",
          "walk_circle",
          "squats",
          "arm_raises",
          "two_people",
          "t_pose"};
}

StatusOr<SimulatorOptions> PresetByName(std::string_view name) {
  if (name == "default") return DefaultPreset();
  if (name == "calibration_walk") return CalibrationWalkPreset();
  SimulatorOptions options = BasePreset();
  MotionOptions& motion = options.people[0].motion;
  if (name == "turning") {
    motion.type = MotionType::kTurnOnSpot;
    motion.turn_rate_deg_per_s = 30.0;
  } else if (name == "walk_circle") {
    motion.type = MotionType::kWalkCircle;
    motion.walk_radius_mm = 1000.0;
    motion.walk_speed_mm_per_s = 800.0;
  } else if (name == "squats") {
    motion.type = MotionType::kSquats;
    motion.period_s = 4.0;
  } else if (name == "arm_raises") {
    motion.type = MotionType::kArmRaises;
    motion.period_s = 6.0;
  } else if (name == "t_pose") {
    motion.type = MotionType::kTPose;
    options.duration_s = 20.0;
    options.phases = {{"t_pose", 0.0, 20.0}};
  } else if (name == "two_people") {
    motion.type = MotionType::kWalkCircle;
    motion.walk_radius_mm = 1300.0;
    motion.walk_speed_mm_per_s = 700.0;
    PersonOptions second;
    second.height_mm = 1620.0;
    second.motion.type = MotionType::kSquats;
    second.motion.period_s = 5.0;
    second.motion.heading_deg = 180.0;
    options.people.push_back(second);
  } else {
    std::string names;
    for (const std::string& n : PresetNames()) names += (names.empty() ? "" : ", ") + n;
    return NotFoundError("unknown preset '" + std::string(name) + "' (known: " + names + ")");
  }
  return options;
}

}  // namespace kinmocap
