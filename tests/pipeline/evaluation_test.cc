// The streaming evaluation of a take's files (pipeline/evaluation.h EvaluateFiles: truth row by row, the
// fused stream frame by frame, each device set by set) against the whole-series EvaluateSession of the same
// files loaded into memory: the same report, bit for bit, with and without the device streams; a damaged
// truth row is an error naming the file and line; the figures themselves against the simulator's truth.
#include "kinmocap/pipeline/evaluation.h"

#include "kinmocap/io/body_stream.h"
#include "kinmocap/io/file_util.h"
#include "kinmocap/io/fused_stream.h"
#include "kinmocap/io/ground_truth_file.h"
#include "kinmocap/sim/simulator.h"

#include "test_dir.h"

#include <filesystem>
#include <fstream>
#include <gtest/gtest.h>

namespace kinmocap {
namespace {

namespace fs = std::filesystem;

class Evaluation : public ::testing::Test {
 protected:
  // A 20 s take of the default rig, its calibration and kinmocap's fusion, written as the commands do.
  static void SetUpTestSuite() {
    test_dir_ = new TestDir("evaluation");
    dir_ = new fs::path(test_dir_->path());
    fs::create_directories(*dir_ / "truth");
    SimulatorOptions options = DefaultPreset();
    const double scale = 20.0 / options.duration_s;  // keep the phases' proportions
    options.duration_s = 20.0;
    for (PhaseOptions& phase : options.phases) {
      phase.start_s *= scale;
      phase.end_s *= scale;
    }
    sim_ = new SimulationResult(Simulate(options));
    paths_ = new std::vector<fs::path>();
    for (std::size_t d = 0; d < sim_->streams.size(); ++d) {
      paths_->push_back(*dir_ / ("device" + std::to_string(d) + ".kmbs"));
      ASSERT_TRUE(WriteBodyStream(paths_->back(), sim_->streams[d]).ok());
    }
    ASSERT_TRUE(WriteGroundTruth(*dir_ / "truth", sim_->truth).ok());
    StatusOr<CalibrateSessionResult> calibration = CalibrateSession(sim_->streams, CalibrateSessionOptions());
    ASSERT_TRUE(calibration.ok()) << calibration.status().ToString();
    rig_ = new RigCalibration(calibration->rig);
    StatusOr<FuseSessionResult> fused = FuseSession(sim_->streams, *rig_, FuseSessionOptions());
    ASSERT_TRUE(fused.ok()) << fused.status().ToString();
    ASSERT_TRUE(WriteFusedStream(*dir_ / "fused.jsonl", fused->fused).ok());
  }
  static void TearDownTestSuite() {
    delete rig_;
    delete paths_;
    delete sim_;
    delete dir_;
    delete test_dir_;
  }

  // What `eval` computed before it streamed: every file loaded whole, EvaluateSession.
  static SessionEvaluation InMemory(bool with_streams) {
    StatusOr<GroundTruth> truth = ReadGroundTruth(*dir_ / "truth");
    EXPECT_TRUE(truth.ok()) << truth.status().ToString();
    StatusOr<FusedSession> fused = ReadFusedStream(*dir_ / "fused.jsonl");
    EXPECT_TRUE(fused.ok()) << fused.status().ToString();
    EvaluationInputs inputs;
    inputs.truth = &*truth;
    inputs.calibration = *rig_;
    if (with_streams) {
      StatusOr<std::vector<DeviceStream>> loaded = LoadDeviceStreams(*paths_);
      EXPECT_TRUE(loaded.ok());
      StatusOr<RigStreams> placed = ApplyRig(*loaded, *rig_);
      EXPECT_TRUE(placed.ok());
      inputs.master_depth_delay_us = placed->streams[0].info.depth_delay_off_color_us;
      StatusOr<SessionSync> sync = SynchronizeSession(placed->streams, SessionSyncOptions());
      EXPECT_TRUE(sync.ok());
      for (std::size_t d = 0; d < placed->streams.size(); ++d) {
        inputs.sources.push_back(DevicePoses(d == 0 ? "master" : "sub" + std::to_string(d),
                                             placed->streams[d],
                                             static_cast<int>(d),
                                             sync->result.sets,
                                             placed->master_color_from_device_depth[d]));
      }
    }
    inputs.sources.push_back(FusedPoses("fused", fused->frames));
    return EvaluateSession(inputs, EvaluationOptions());
  }

  static StatusOr<SessionEvaluation> Streamed(const SessionSources* sources) {
    EvaluationFiles files;
    files.truth_dir = *dir_ / "truth";
    files.fused_jsonl = *dir_ / "fused.jsonl";
    files.streams = sources;
    files.rig = rig_;
    std::vector<std::string> warnings;
    return EvaluateFiles(files, EvaluationOptions(), &warnings);
  }

  static TestDir* test_dir_;
  static fs::path* dir_;
  static SimulationResult* sim_;
  static std::vector<fs::path>* paths_;
  static RigCalibration* rig_;
};

TestDir* Evaluation::test_dir_ = nullptr;
fs::path* Evaluation::dir_ = nullptr;
SimulationResult* Evaluation::sim_ = nullptr;
std::vector<fs::path>* Evaluation::paths_ = nullptr;
RigCalibration* Evaluation::rig_ = nullptr;

TEST_F(Evaluation, StreamingFilesEqualTheWholeTakeInMemory) {
  StatusOr<SessionSources> sources = OpenSessionSources(*paths_);
  ASSERT_TRUE(sources.ok()) << sources.status().ToString();
  StatusOr<SessionEvaluation> streamed = Streamed(&*sources);
  ASSERT_TRUE(streamed.ok()) << streamed.status().ToString();
  const SessionEvaluation memory = InMemory(true);
  EXPECT_EQ(EvaluationToJson(*streamed).dump(), EvaluationToJson(memory).dump());
  EXPECT_EQ(FormatEvaluationTable(*streamed), FormatEvaluationTable(memory));
  ASSERT_EQ(streamed->sources.size(), 4u);
  EXPECT_EQ(streamed->truth_samples, 600);  // 20 s at 30 fps, one person
}

TEST_F(Evaluation, FusedAloneEqualsTooAndMeetsTheTruth) {
  StatusOr<SessionEvaluation> streamed = Streamed(nullptr);
  ASSERT_TRUE(streamed.ok()) << streamed.status().ToString();
  const SessionEvaluation memory = InMemory(false);
  EXPECT_EQ(EvaluationToJson(*streamed).dump(), EvaluationToJson(memory).dump());
  ASSERT_EQ(streamed->sources.size(), 1u);
  const SourceEvaluation& fused = streamed->sources[0];
  ASSERT_TRUE(fused.all.overall.mean_mm.has_value());
  // kinmocap's fusion on the default rig: about 20 mm (docs/results.md); nearly every joint evaluated.
  EXPECT_LT(*fused.all.overall.mean_mm, 40.0);
  EXPECT_GT(*fused.all.overall.mean_mm, 5.0);
  EXPECT_GT(fused.all.overall.coverage, 0.95);
  EXPECT_EQ(fused.phases.size(), sim_->truth.phases.size());
  ASSERT_EQ(streamed->calibration.size(), 2u);  // the subordinates
}

TEST_F(Evaluation, DamagedTruthRowIsAnErrorNamingFileAndLine) {
  const fs::path damaged = *dir_ / "damaged";
  fs::create_directories(damaged / "truth");
  for (const std::string_view name : {kGroundTruthJsonName, kGroundTruthJointsName}) {
    fs::copy_file(*dir_ / "truth" / name, damaged / "truth" / name);
  }
  // Line 101 loses its last field.
  StatusOr<std::string> csv = ReadFileToString(damaged / "truth" / kGroundTruthJointsName);
  ASSERT_TRUE(csv.ok());
  std::size_t pos = 0;
  for (int line = 1; line < 101; ++line) pos = csv->find('\n', pos) + 1;
  const std::size_t end = csv->find('\n', pos);
  const std::size_t last_comma = csv->rfind(',', end);
  csv->erase(last_comma, end - last_comma);
  ASSERT_TRUE(WriteFileAtomically(damaged / "truth" / kGroundTruthJointsName, *csv).ok());

  EvaluationFiles files;
  files.truth_dir = damaged / "truth";
  files.fused_jsonl = *dir_ / "fused.jsonl";
  std::vector<std::string> warnings;
  StatusOr<SessionEvaluation> result = EvaluateFiles(files, EvaluationOptions(), &warnings);
  ASSERT_FALSE(result.ok());
  EXPECT_NE(result.status().message().find(std::string(kGroundTruthJointsName) + ":101"), std::string::npos)
      << result.status().ToString();
}

}  // namespace
}  // namespace kinmocap
