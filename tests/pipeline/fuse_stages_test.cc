// The streaming fuse (pipeline/fuse_stages.h) against the in-memory FuseSession on the simulated rig:
// the same bytes in every output, with and without depth offsets; a damaged frame in the middle of a
// take is an error naming the file and frame and leaves no output; the motion window reads at most
// its seconds and rewinds the sources.
#include "kinmocap/pipeline/fuse_stages.h"

#include "kinmocap/eval/quality.h"
#include "kinmocap/io/body_stream.h"
#include "kinmocap/io/calibration_file.h"
#include "kinmocap/io/file_util.h"
#include "kinmocap/sim/simulator.h"

#include <filesystem>
#include <fstream>
#include <gtest/gtest.h>
#include <unistd.h>

namespace kinmocap {
namespace {

namespace fs = std::filesystem;

class FuseStages : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    SimulatorOptions options = DefaultPreset();
    sim_ = new SimulationResult(Simulate(options));
    StatusOr<CalibrateSessionResult> calibration = CalibrateSession(sim_->streams, CalibrateSessionOptions());
    ASSERT_TRUE(calibration.ok()) << calibration.status().ToString();
    rig_ = new RigCalibration(calibration->rig);
  }
  static void TearDownTestSuite() {
    delete rig_;
    delete sim_;
  }

  void SetUp() override {
    dir_ = fs::temp_directory_path() / ("kinmocap_fuse_stages_" + std::to_string(::getpid()) + "_" +
                                        ::testing::UnitTest::GetInstance()->current_test_info()->name());
    fs::remove_all(dir_);
    fs::create_directories(dir_);
    for (std::size_t d = 0; d < sim_->streams.size(); ++d) {
      paths_.push_back(dir_ / ("device" + std::to_string(d) + ".kmbs"));
      ASSERT_TRUE(WriteBodyStream(paths_.back(), sim_->streams[d]).ok());
    }
  }
  void TearDown() override { fs::remove_all(dir_); }

  FileFuseSink::Paths OutputPaths() const {
    return {dir_ / "fused.jsonl", dir_ / "fused.csv", dir_ / "angles.csv", dir_ / "projections.csv"};
  }

  static std::string Read(const fs::path& path) {
    StatusOr<std::string> text = ReadFileToString(path);
    EXPECT_TRUE(text.ok()) << text.status().ToString();
    return text.ok() ? *text : std::string();
  }

  // Streams the files through FuseSources into a FileFuseSink and compares every output with the
  // in-memory FuseSession of the same streams.
  void ExpectStreamingEqualsInMemory(const RigCalibration& rig, const FuseSessionOptions& options) {
    StatusOr<FuseSessionResult> memory = FuseSession(sim_->streams, rig, options);
    ASSERT_TRUE(memory.ok()) << memory.status().ToString();
    StatusOr<SessionSources> sources = OpenSessionSources(paths_);
    ASSERT_TRUE(sources.ok()) << sources.status().ToString();
    FileFuseSink sink(OutputPaths(), options.zero_distortion);
    StatusOr<FuseSessionResult> streamed = FuseSources(*sources, rig, options, &sink);
    ASSERT_TRUE(streamed.ok()) << streamed.status().ToString();
    ASSERT_TRUE(sink.Close().ok());

    EXPECT_EQ(Read(dir_ / "fused.jsonl"), FusedSessionToJsonLines(memory->fused));
    EXPECT_EQ(Read(dir_ / "fused.csv"), FusedSessionToCsv(memory->fused));
    EXPECT_EQ(Read(dir_ / "angles.csv"), AnglesToCsv(memory->angles));
    EXPECT_EQ(Read(dir_ / "projections.csv"), ProjectionsToCsv(memory->projections, options.zero_distortion));
    EXPECT_EQ(streamed->quality, memory->quality);
    EXPECT_EQ(streamed->sync.result.sets.size(), memory->fused.frames.size());
    EXPECT_EQ(
        SyncReportToJson(streamed->sync.result.report, streamed->fused.device_serials, streamed->sync.clock),
        SyncReportToJson(memory->sync.result.report, memory->fused.device_serials, memory->sync.clock));
    EXPECT_EQ(streamed->robust_stats.num_output_bodies, memory->robust_stats.num_output_bodies);
    EXPECT_GT(memory->fused.frames.size(), 1000u);
  }

  static SimulationResult* sim_;
  static RigCalibration* rig_;
  fs::path dir_;
  std::vector<fs::path> paths_;
};

SimulationResult* FuseStages::sim_ = nullptr;
RigCalibration* FuseStages::rig_ = nullptr;

TEST_F(FuseStages, StreamingFromFilesEqualsInMemoryFusion) { ExpectStreamingEqualsInMemory(*rig_, {}); }

TEST_F(FuseStages, PaperRuleStreamsTheSame) {
  FuseSessionOptions options;
  options.fusion.method = FusionMethod::kPaper;
  ExpectStreamingEqualsInMemory(*rig_, options);
}

TEST_F(FuseStages, DepthOffsetsAreAppliedByTheRigMapInBothPaths) {
  RigCalibration rig = *rig_;
  rig.devices[1].depth_offset_mm = 15.0;
  ExpectStreamingEqualsInMemory(rig, {});
  // The offset changed what fusion saw: the fused stream differs from the one without it.
  StatusOr<FuseSessionResult> with = FuseSession(sim_->streams, rig, {});
  StatusOr<FuseSessionResult> without = FuseSession(sim_->streams, *rig_, {});
  ASSERT_TRUE(with.ok() && without.ok());
  EXPECT_NE(FusedSessionToJsonLines(with->fused), FusedSessionToJsonLines(without->fused));
}

TEST_F(FuseStages, DeviceJointMapRemovesTheOffsetAlongTheRay) {
  const DeviceJointMap map(Rigid3d(), 20.0);
  const Eigen::Vector3f p(0.0f, 0.0f, 2000.0f);
  EXPECT_NEAR(map.CorrectedDeviceJoint(p).z(), 1980.0f, 1e-3f);
  EXPECT_NEAR((map.MasterColorFromDeviceJoint(p) - Eigen::Vector3d(0, 0, 1980)).norm(), 0.0, 1e-3);
  const DeviceJointMap none(Rigid3d(), 0.0);
  EXPECT_EQ(none.CorrectedDeviceJoint(p), p);
}

// The residual of `quality` for device d ("calibration residual device d vs device 0: RMS X mm ...").
double ResidualRmsMm(const std::vector<std::string>& quality, int d) {
  const std::string prefix = "calibration residual device " + std::to_string(d) + " vs device 0: RMS ";
  for (const std::string& line : quality) {
    if (line.rfind(prefix, 0) == 0) return std::stod(line.substr(prefix.size()));
  }
  ADD_FAILURE() << "no residual line for device " << d;
  return 0.0;
}

TEST(FuseQuality, MirroredBodiesAreScoredWithTheLabelsFusionUses) {
  // The person turns on the spot, so each camera sees the back for a while and reports the skeleton
  // left/right mirrored (docs/simulator.md). With the true extrinsics the residual must read as the
  // per-device error (tens of mm), not as the distance between a left and a right arm.
  SimulatorOptions options = *PresetByName("turning");
  options.duration_s = 20.0;
  const SimulationResult sim = Simulate(options);
  const RigCalibration rig = TrueRigCalibration(sim.truth);
  StatusOr<FuseSessionResult> fused = FuseSession(sim.streams, rig, {});
  ASSERT_TRUE(fused.ok()) << fused.status().ToString();
  bool swapped = false;
  for (const std::string& line : fused->quality)
    swapped = swapped || line.find("mirror-swapped") != std::string::npos;
  EXPECT_TRUE(swapped);

  // Label by label (the residual before), the mirrored sets dominate it.
  std::vector<Rigid3d> transforms;
  for (std::size_t d = 0; d < rig.devices.size(); ++d)
    transforms.push_back(rig.MasterColorFromDeviceDepth(d));
  std::vector<std::size_t> all(fused->sync.result.sets.size());
  for (std::size_t i = 0; i < all.size(); ++i) all[i] = i;
  const CalibrationResidualReport label_by_label =
      CalibrationResidual(sim.streams, fused->sync.result.sets, transforms, all, QualityOptions());
  for (int d = 1; d < static_cast<int>(rig.devices.size()); ++d) {
    const double rms = ResidualRmsMm(fused->quality, d);
    EXPECT_LT(rms, 70.0) << "device " << d;
    ASSERT_GT(label_by_label.devices[d].overall.samples, 0);
    EXPECT_LT(rms, label_by_label.devices[d].overall.rms_mm) << "device " << d;
  }
}

TEST_F(FuseStages, DamagedFrameMidTakeIsAnErrorAndLeavesNoOutput) {
  // Flip a byte in the middle of device 1's file: its frame checksum fails there.
  const std::uintmax_t size = fs::file_size(paths_[1]);
  {
    std::fstream file(paths_[1], std::ios::in | std::ios::out | std::ios::binary);
    file.seekg(static_cast<std::streamoff>(size / 2));
    char byte = 0;
    file.read(&byte, 1);
    file.seekp(static_cast<std::streamoff>(size / 2));
    byte = static_cast<char>(byte ^ 0x5A);
    file.write(&byte, 1);
  }
  StatusOr<SessionSources> sources = OpenSessionSources(paths_);
  ASSERT_TRUE(sources.ok()) << sources.status().ToString();  // the header is intact
  {
    FileFuseSink sink(OutputPaths(), false);
    StatusOr<FuseSessionResult> result = FuseSources(*sources, *rig_, {}, &sink);
    ASSERT_FALSE(result.ok());
    EXPECT_NE(result.status().message().find(paths_[1].string()), std::string::npos)
        << result.status().ToString();
    EXPECT_NE(result.status().message().find("frame"), std::string::npos) << result.status().ToString();
  }
  for (const fs::path& output : {dir_ / "fused.jsonl", dir_ / "fused.csv", dir_ / "angles.csv"}) {
    EXPECT_FALSE(fs::exists(output)) << output;
  }
  std::size_t files = 0;
  for (const auto& entry : fs::directory_iterator(dir_)) files += entry.is_regular_file() ? 1 : 0;
  EXPECT_EQ(files, paths_.size());  // only the inputs: no temporary left
}

TEST_F(FuseStages, MotionWindowReadsItsSecondsAndRewinds) {
  StatusOr<SessionSources> sources = OpenSessionSources(paths_);
  ASSERT_TRUE(sources.ok());
  bool truncated = false;
  StatusOr<std::vector<DeviceStream>> window = ReadMotionWindow(sources->pointers(), 5.0, &truncated);
  ASSERT_TRUE(window.ok()) << window.status().ToString();
  EXPECT_TRUE(truncated);
  for (const DeviceStream& stream : *window) {
    ASSERT_FALSE(stream.frames.empty());
    EXPECT_LE(stream.frames.back().device_timestamp.count() - stream.frames.front().device_timestamp.count(),
              5'000'000);
    EXPECT_GT(stream.frames.size(), 140u);  // 30 fps
  }
  BodyFrame first;
  StatusOr<bool> more = sources->sources[0]->Next(&first);
  ASSERT_TRUE(more.ok() && *more);
  EXPECT_EQ(first.device_timestamp, sim_->streams[0].frames[0].device_timestamp);
}

TEST_F(FuseStages, FileSourcesAreSanitizedLikeLoadedStreams) {
  // A repeated timestamp and an impossible joint in device 2's stream.
  DeviceStream stream = sim_->streams[2];
  stream.frames[10].device_timestamp = stream.frames[9].device_timestamp;
  ASSERT_FALSE(stream.frames[20].bodies.empty());
  stream.frames[20].bodies[0].joints[3].position_mm.x() = 3e8f;
  ASSERT_TRUE(WriteBodyStream(paths_[2], stream).ok());
  StatusOr<DeviceStream> loaded = LoadDeviceStream(paths_[2]);
  ASSERT_TRUE(loaded.ok());
  StatusOr<SessionSources> sources = OpenSessionSources({paths_[2]});
  ASSERT_TRUE(sources.ok());
  std::vector<BodyFrame> frames;
  BodyFrame frame;
  while (true) {
    StatusOr<bool> more = sources->sources[0]->Next(&frame);
    ASSERT_TRUE(more.ok()) << more.status().ToString();
    if (!*more) break;
    frames.push_back(frame);
  }
  ASSERT_EQ(frames.size(), loaded->frames.size());
  EXPECT_EQ(frames.size(), stream.frames.size() - 1);
  for (std::size_t f = 0; f < frames.size(); ++f) {
    ASSERT_EQ(frames[f].device_timestamp, loaded->frames[f].device_timestamp);
    ASSERT_EQ(frames[f].bodies.size(), loaded->frames[f].bodies.size());
    for (std::size_t b = 0; b < frames[f].bodies.size(); ++b) {
      for (int j = 0; j < kNumJoints; ++j) {
        ASSERT_EQ(frames[f].bodies[b].joints[j].position_mm,
                  loaded->frames[f].bodies[b].joints[j].position_mm);
        ASSERT_EQ(frames[f].bodies[b].joints[j].confidence, loaded->frames[f].bodies[b].joints[j].confidence);
      }
    }
  }
  // Strict: the timeline pass fails naming the file and the drop.
  StatusOr<SessionSources> strict = OpenSessionSources({paths_[2]}, StreamLoadOptions{.strict = true});
  ASSERT_TRUE(strict.ok());
  StatusOr<std::vector<DeviceStream>> timelines = ReadTimelines(*strict);
  ASSERT_FALSE(timelines.ok());
  EXPECT_NE(timelines.status().message().find("device timestamps not increasing"), std::string::npos);
  EXPECT_NE(timelines.status().message().find(paths_[2].string()), std::string::npos);
}

TEST_F(FuseStages, CalibrationFromFilesEqualsInMemoryCalibration) {
  // In memory: the same files loaded whole (their factory calibrations went through the file's JSON).
  StatusOr<std::vector<DeviceStream>> loaded = LoadDeviceStreams(paths_);
  ASSERT_TRUE(loaded.ok());
  StatusOr<CalibrateSessionResult> memory = CalibrateSession(*loaded, CalibrateSessionOptions());
  ASSERT_TRUE(memory.ok());
  StatusOr<SessionSources> sources = OpenSessionSources(paths_);
  ASSERT_TRUE(sources.ok());
  std::string note = "not cleared";
  StatusOr<CalibrateSessionResult> streamed = CalibrateSources(*sources, CalibrateSessionOptions(), &note);
  ASSERT_TRUE(streamed.ok()) << streamed.status().ToString();
  EXPECT_EQ(RigCalibrationToJson(streamed->rig), RigCalibrationToJson(memory->rig));
  EXPECT_TRUE(note.empty());  // a 60-s take is not subsampled
  ASSERT_EQ(streamed->holdout.size(), memory->holdout.size());
  for (std::size_t i = 0; i < memory->holdout.size(); ++i) {
    EXPECT_EQ(streamed->holdout[i].pairs, memory->holdout[i].pairs);
    EXPECT_EQ(streamed->holdout[i].median_mm, memory->holdout[i].median_mm);
  }
  EXPECT_EQ(streamed->sync.result.sets.size(), memory->sync.result.sets.size());
}

TEST_F(FuseStages, SessionErrorsMatchLoadDeviceStreams) {
  EXPECT_FALSE(OpenSessionSources({}).ok());
  StatusOr<SessionSources> twice = OpenSessionSources({paths_[0], paths_[0]});
  ASSERT_FALSE(twice.ok());
  EXPECT_NE(twice.status().message().find("appears in two streams"), std::string::npos);
  // Master first whatever the order given.
  StatusOr<SessionSources> reversed = OpenSessionSources({paths_[2], paths_[1], paths_[0]});
  ASSERT_TRUE(reversed.ok());
  EXPECT_EQ(reversed->sources[0]->info().role, DeviceRole::kMaster);
  EXPECT_EQ(reversed->paths[0], paths_[0]);
}

}  // namespace
}  // namespace kinmocap
