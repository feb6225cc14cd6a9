// The command implementations (commands/commands.h) called directly, as main.cc calls them: a short
// simulated take through simulate -> calibrate -> fuse -> angles -> eval, judged against the simulator's
// truth; the refusals and their messages (bad options, an output that is an input, another take's files in
// the simulation folder); info on the files the chain writes. The built binary is driven end to end by the
// scripts beside this file.
#include "kinmocap/io/c3d.h"
#include "kinmocap/io/file_util.h"
#include "kinmocap/io/fused_stream.h"
#include "kinmocap/io/session_store.h"

#include "commands/commands.h"
#include "test_dir.h"

#include <algorithm>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <functional>
#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <nlohmann/json.hpp>
#include <sstream>

namespace kinmocap {
namespace {

namespace fs = std::filesystem;
using ::testing::HasSubstr;
using ::testing::Not;

class Commands : public ::testing::Test {
 protected:
  // One 8 s take of the default rig (3 devices) for every test; it is only read.
  static void SetUpTestSuite() {
    take_ = new TestDir("commands_take");
    SimulateCommandOptions simulate;
    simulate.out_dir = take_->path();
    simulate.duration_s = 8.0;
    std::ostringstream out;
    const Status status = RunSimulateImpl(simulate, out);
    ASSERT_TRUE(status.ok()) << status.ToString();
  }
  static void TearDownTestSuite() { delete take_; }

  // The take's body streams, master first.
  static std::vector<fs::path> Streams() {
    std::vector<fs::path> streams;
    for (const fs::directory_entry& entry : fs::directory_iterator(take_->path())) {
      if (entry.path().extension() == ".kmbs") streams.push_back(entry.path());
    }
    std::sort(streams.begin(), streams.end());
    return streams;
  }

  // The take calibrated (dir_/calib.json) and fused into `out_dir`; the fuse options used.
  FuseCommandOptions CalibrateAndFuse(const fs::path& out_dir) {
    std::ostringstream out;
    CalibrateCommandOptions calibrate;
    calibrate.streams = Streams();
    calibrate.out = dir_ / "calib.json";
    EXPECT_TRUE(RunCalibrateImpl(calibrate, out).ok()) << out.str();
    FuseCommandOptions fuse;
    fuse.streams = Streams();
    fuse.calib = calibrate.out;
    fuse.out_dir = out_dir;
    EXPECT_TRUE(RunFuseImpl(fuse, out).ok()) << out.str();
    return fuse;
  }

  static nlohmann::json ReadJson(const fs::path& path) {
    StatusOr<std::string> text = ReadFileToString(path);
    EXPECT_TRUE(text.ok()) << text.status().ToString();
    return text.ok() ? nlohmann::json::parse(*text) : nlohmann::json();
  }

  static std::size_t CountLines(const fs::path& path) {
    std::ifstream in(path);
    std::size_t lines = 0;
    for (std::string line; std::getline(in, line);) ++lines;
    return lines;
  }

  static TestDir* take_;
  TestDir test_dir_{"commands"};
  const fs::path dir_ = test_dir_.path();
};

TestDir* Commands::take_ = nullptr;

TEST_F(Commands, SimulateWritesEveryFileOfTheTake) {
  const std::vector<fs::path> streams = Streams();
  ASSERT_EQ(streams.size(), 3u);
  EXPECT_EQ(streams[0].filename().string().rfind("device0_", 0), 0u);
  EXPECT_TRUE(fs::is_regular_file(take_->path() / "options.json"));
  EXPECT_TRUE(fs::is_regular_file(take_->path() / "truth" / "ground_truth.json"));
  EXPECT_EQ(ReadJson(take_->path() / "options.json")["duration_s"], 8.0);
}

TEST_F(Commands, CalibrateFuseAnglesEvalMeetTheTruth) {
  std::ostringstream out;
  CalibrateCommandOptions calibrate;
  calibrate.streams = Streams();
  calibrate.out = dir_ / "calib.json";
  ASSERT_TRUE(RunCalibrateImpl(calibrate, out).ok()) << out.str();
  EXPECT_THAT(out.str(), HasSubstr("wrote " + calibrate.out.string()));
  EXPECT_TRUE(fs::is_regular_file(dir_ / "calib.options.json"));

  FuseCommandOptions fuse;
  fuse.streams = Streams();
  fuse.calib = calibrate.out;
  fuse.out_dir = dir_ / "fused";
  const Status fused = RunFuseImpl(fuse, out);
  ASSERT_TRUE(fused.ok()) << fused.ToString();
  EXPECT_THAT(out.str(), HasSubstr("synchronized sets: 240 "));  // 8 s at 30 fps
  for (const char* name : {"fused.jsonl",
                           "fused.csv",
                           "angles.csv",
                           "projections.csv",
                           "sync_report.json",
                           "options.json",
                           "quality.txt",
                           "quality.json"}) {
    EXPECT_TRUE(fs::is_regular_file(fuse.out_dir / name)) << name;
  }
  // quality.json holds the numbers of quality.txt, unrounded.
  const nlohmann::json quality = ReadJson(fuse.out_dir / "quality.json");
  EXPECT_EQ(quality["format"], "kinmocap-quality");
  ASSERT_EQ(quality["calibration_residual"]["devices"].size(), 2u);
  char rms[32];
  std::snprintf(
      rms, sizeof(rms), "RMS %.1f mm", quality["calibration_residual"]["devices"][0]["rms_mm"].get<double>());
  StatusOr<std::string> quality_text = ReadFileToString(fuse.out_dir / "quality.txt");
  ASSERT_TRUE(quality_text.ok());
  EXPECT_THAT(*quality_text, HasSubstr(std::string("calibration residual device 1 vs device 0: ") + rms));
  EXPECT_EQ(ReadJson(fuse.out_dir / "options.json")["command"], "fuse");

  // One person in every frame: one angle row per fused frame (each file: a header line, then a line per
  // frame or row).
  AnglesCommandOptions angles;
  angles.fused = fuse.out_dir / "fused.jsonl";
  angles.out = dir_ / "angles.csv";
  ASSERT_TRUE(RunAnglesImpl(angles, out).ok());
  EXPECT_EQ(CountLines(angles.out), 241u);
  EXPECT_EQ(CountLines(angles.out), CountLines(angles.fused));
  EXPECT_EQ(CountLines(angles.out), CountLines(fuse.out_dir / "angles.csv"));

  EvalCommandOptions eval;
  eval.truth_dir = take_->path() / "truth";
  eval.fused = fuse.out_dir;
  eval.streams = Streams();
  eval.calib = calibrate.out;
  eval.report = dir_ / "report.json";
  const Status evaluated = RunEvalImpl(eval, out);
  ASSERT_TRUE(evaluated.ok()) << evaluated.ToString();
  const nlohmann::json report = ReadJson(eval.report);
  ASSERT_EQ(report["command"], "eval");
  const nlohmann::json& sources = report["evaluation"]["sources"];
  ASSERT_EQ(sources.size(), 4u);  // master, sub1, sub2, fused
  EXPECT_EQ(sources[3]["name"], "fused");
  const double fused_mm = sources[3]["all"]["mpjpe_mm"];
  // The simulated tracker's error on this rig is 20-40 mm per device (docs/simulator.md); fusion beats the
  // best single device and covers nearly every truth joint.
  double best_device_mm = 1e9;
  for (int d = 0; d < 3; ++d)
    best_device_mm = std::min<double>(best_device_mm, sources[d]["all"]["mpjpe_mm"]);
  EXPECT_LT(fused_mm, best_device_mm);
  EXPECT_LT(fused_mm, 40.0);
  EXPECT_GT(sources[3]["all"]["coverage"].get<double>(), 0.95);
  // The subordinates' calibration against the truth's extrinsics.
  ASSERT_EQ(report["evaluation"]["calibration"].size(), 2u);
  for (const nlohmann::json& device : report["evaluation"]["calibration"]) {
    EXPECT_LT(device["translation_error_mm"].get<double>(), 40.0) << device.dump();
    EXPECT_LT(device["rotation_error_deg"].get<double>(), 1.0) << device.dump();
  }

  // info reads what the chain wrote.
  std::ostringstream info_out;
  InfoCommandOptions info;
  info.file = calibrate.out;
  info.json = true;
  ASSERT_TRUE(RunInfoImpl(info, info_out).ok());
  const nlohmann::json described = nlohmann::json::parse(info_out.str());
  EXPECT_EQ(described["kind"], "rig calibration");
  EXPECT_EQ(described["devices"].size(), 3u);
}

// The visual report of a fused take: every plot, the summary's numbers (those of the fused stream), the
// inputs untouched; a demo-style folder (fused/ inside) works too; bad input is one error naming the file.
TEST_F(Commands, ReportShowsTheFusedTake) {
  const FuseCommandOptions fuse = CalibrateAndFuse(dir_ / "take" / "fused");  // as demo lays it out
  ASSERT_FALSE(HasFailure());
  auto digest = [&]() {
    std::string all;
    for (const char* name : {"fused.jsonl", "angles.csv", "sync_report.json", "quality.json"}) {
      StatusOr<std::string> text = ReadFileToString(fuse.out_dir / name);
      all += text.ok() ? *text : std::string("missing");
    }
    return std::hash<std::string>()(all);
  };
  const std::size_t before = digest();

  ReportCommandOptions report;
  report.dir = fuse.out_dir;
  report.out = dir_ / "report.html";
  std::ostringstream report_out;
  const Status made = RunReportImpl(report, report_out);
  ASSERT_TRUE(made.ok()) << made.ToString();
  EXPECT_THAT(report_out.str(), HasSubstr("wrote " + report.out.string() + ": 15 plots, "));
  EXPECT_THAT(report_out.str(), HasSubstr("240 fused frames, 3 devices"));
  EXPECT_EQ(digest(), before);  // the inputs are untouched
  StatusOr<std::string> html = ReadFileToString(report.out);
  ASSERT_TRUE(html.ok());
  for (const char* id : {"angles-hip-knee",
                         "angles-arms",
                         "coverage",
                         "confidence",
                         "residuals",
                         "residuals-groups",
                         "sync-offsets",
                         "sync-frames",
                         "bones-legs",
                         "bones-hands-head"}) {
    EXPECT_THAT(*html, HasSubstr(std::string("<figure class=\"plot\" id=\"") + id + "\">")) << id;
  }
  const std::size_t frames = CountLines(fuse.out_dir / "fused.jsonl") - 1;  // a header, then a frame a line
  EXPECT_EQ(frames, 240u);
  EXPECT_THAT(*html,
              HasSubstr("<td class=\"value\" id=\"summary-frames\">" + std::to_string(frames) + "</td>"));
  EXPECT_THAT(*html, HasSubstr("<td class=\"value\" id=\"summary-devices\">3</td>"));
  EXPECT_THAT(*html, HasSubstr("<td class=\"value\" id=\"summary-take\">fused</td>"));
  const nlohmann::json sync = ReadJson(fuse.out_dir / "sync_report.json");
  EXPECT_THAT(*html,
              HasSubstr("id=\"summary-sync-residual\">" + std::to_string(sync["max_residual_us"].get<int>()) +
                        " µs</td>"));
  EXPECT_THAT(*html, Not(HasSubstr("http")));
  EXPECT_THAT(*html, Not(HasSubstr("class=\"empty\"")));  // every plot has data

  // The demo layout: DIR/fused/fused.jsonl; the title from the option.
  report.dir = dir_ / "take";
  report.title = "walk & squat";
  report.out = dir_ / "demo_report.html";
  ASSERT_TRUE(RunReportImpl(report, report_out).ok());
  html = ReadFileToString(report.out);
  ASSERT_TRUE(html.ok());
  EXPECT_THAT(*html, HasSubstr("<title>kinmocap report: walk &amp; squat</title>"));

  // Refusals: the page may not replace an input; a folder without a fused stream; a damaged input.
  report.dir = fuse.out_dir;
  report.out = fuse.out_dir / "fused.jsonl";
  EXPECT_THAT(RunReportImpl(report, report_out).message(), HasSubstr("is the input"));
  report.out = dir_ / "bad.html";
  report.dir = dir_;
  EXPECT_THAT(RunReportImpl(report, report_out).message(), HasSubstr("holds no fused.jsonl"));
  const fs::path damaged = dir_ / "damaged";
  fs::create_directories(damaged);
  for (const char* name : {"fused.jsonl", "angles.csv", "quality.json"}) {
    fs::copy_file(fuse.out_dir / name, damaged / name);
  }
  {
    std::ofstream sync_file(damaged / "sync_report.json");
    sync_file << R"({"format":"kinmocap-sync-report","sets_made":"many"})";
  }
  report.dir = damaged;
  const Status bad = RunReportImpl(report, report_out);
  EXPECT_EQ(bad.message(), (damaged / "sync_report.json").string() + ": sets_made: expected an integer");
  EXPECT_FALSE(fs::exists(report.out));
  // A missing optional input: the page is made, its plots say so.
  fs::remove(damaged / "sync_report.json");
  ASSERT_TRUE(RunReportImpl(report, report_out).ok());
  html = ReadFileToString(report.out);
  ASSERT_TRUE(html.ok());
  EXPECT_THAT(*html, HasSubstr("sync_report.json is missing"));
}

// The exports of one fused stream agree with each other and with it: the C3D (read back by kinmocap's C3D
// reader) holds the TRC's positions, kinmocap's sigma as residual, and the contributing devices.
TEST_F(Commands, ExportsRoundTripThroughTheC3dReader) {
  std::ostringstream out;
  const FuseCommandOptions fuse = CalibrateAndFuse(dir_ / "fused");
  ASSERT_FALSE(HasFailure());
  const fs::path fused = fuse.out_dir / "fused.jsonl";

  ExportCommandOptions trc;
  trc.fused = fused;
  trc.format = "trc";
  trc.out = dir_ / "take.trc";
  trc.up = "z";
  ASSERT_TRUE(RunExportImpl(trc, out).ok()) << out.str();
  ExportCommandOptions c3d;
  c3d.fused = fused;
  c3d.format = "c3d";
  c3d.out = dir_ / "take.c3d";
  ASSERT_TRUE(RunExportImpl(c3d, out).ok()) << out.str();
  const StatusOr<C3dFile> file = ReadC3dFile(c3d.out);
  ASSERT_TRUE(file.ok()) << file.status().ToString();
  ASSERT_EQ(file->point_labels.size(), 32u);
  EXPECT_EQ(file->point_labels[0], "PELVIS");
  EXPECT_EQ(file->point_labels[31], "EAR_RIGHT");
  EXPECT_NEAR(file->point_rate_hz, 30.0, 0.01);
  EXPECT_EQ(file->point_units, "mm");

  // The TRC's rows (frame, time, 32 x 3 coordinates) against the C3D's points.
  std::ifstream in(trc.out);
  std::vector<std::vector<std::string>> rows;
  for (std::string line; std::getline(in, line);) {
    std::vector<std::string> cells;
    std::stringstream cells_in(line);
    for (std::string cell; std::getline(cells_in, cell, '\t');) cells.push_back(cell);
    if (!cells.empty() && !cells[0].empty() && std::isdigit(static_cast<unsigned char>(cells[0][0])) &&
        cells.size() > 3)
      rows.push_back(cells);
  }
  ASSERT_GT(rows.size(), 200u);
  rows.erase(rows.begin());  // the header values line (DataRate ...) starts with a digit too
  const int frames = file->frame_count;
  ASSERT_EQ(static_cast<std::size_t>(frames), rows.size());
  double worst_mm = 0.0;
  int valid = 0;
  for (int f = 0; f < frames; ++f) {
    for (int j = 0; j < 32; ++j) {
      const C3dPoint& point = file->Point(f, j);
      const std::string& x = rows[f][2 + 3 * j];
      ASSERT_EQ(point.valid(), !x.empty()) << "frame " << f << " joint " << j;
      if (!point.valid()) continue;
      ++valid;
      for (int axis = 0; axis < 3; ++axis) {
        worst_mm = std::max(worst_mm, std::abs(point.position[axis] - std::stod(rows[f][2 + 3 * j + axis])));
      }
    }
  }
  EXPECT_GT(valid, frames * 30);
  EXPECT_LT(worst_mm, 0.001);  // TRC's 3 decimals against C3D's float32 at a few metres

  // Residuals are the fused sigma (stored in 0.1 mm steps); the camera mask names the devices.
  const StatusOr<FusedSession> session = ReadFusedStream(fused);
  ASSERT_TRUE(session.ok());
  const FusedJoint& knee = session->frames[0].bodies[0].joints[Index(JointId::kKneeLeft)];
  const C3dPoint& knee_point = file->Point(0, Index(JointId::kKneeLeft));
  EXPECT_NEAR(knee_point.residual, knee.sigma_mm, 0.051);
  EXPECT_EQ(knee_point.camera_mask, knee.contributing_devices & 0x7Fu);
}

// `info SESSION.kmsession`: the state, the devices with their frames, the duration (host time: a device's
// clock may restart within a session), IMU samples, events, sets, fused frames and whether a rig calibration
// is stored.
TEST(InfoCommand, SummarizesASessionFile) {
  TestDir dir("info_session");
  const std::filesystem::path path = dir.path() / "take.kmsession";
  std::vector<DeviceInfo> devices(2);
  devices[0].serial = "000111";
  devices[0].role = DeviceRole::kMaster;
  devices[1].serial = "000222";
  devices[1].role = DeviceRole::kSubordinate;
  StatusOr<std::unique_ptr<SessionWriter>> writer = SessionWriter::Create(path, {}, devices);
  ASSERT_TRUE(writer.ok()) << writer.status().message();
  for (int s = 0; s < 31; ++s) {
    LiveBodyFrame frame;
    frame.frame.device_index = s % 2;
    // Device 1's clock reads 10 s ahead (it restarted): the duration must not span the two clocks.
    frame.frame.device_timestamp =
        std::chrono::microseconds(1000000 + 33333 * (s / 2) + (s % 2) * 10'000'000);
    frame.sequence = s / 2;
    frame.host_timestamp_us = 5'000'000 + 33333 * (s / 2) + 20000;  // arrival on this PC's clock
    (*writer)->AddFrame(frame);
  }
  (*writer)->AddImu(LiveImuSample{});
  (*writer)->AddEvent(RigEvent{0, 1, RigEventKind::kLost, 0, "device lost"});
  (*writer)->AddSet(SessionSet{0, 1000000, 160, {0, 0}, "complete", 0});
  (*writer)->AddFused(0, FusedFrame{});
  ASSERT_TRUE((*writer)->Finish("stopped: device lost").ok());

  InfoCommandOptions info;
  info.file = path;
  std::ostringstream text;
  ASSERT_TRUE(RunInfoImpl(info, text).ok());
  EXPECT_THAT(text.str(), ::testing::HasSubstr("(session, 2 devices)"));
  EXPECT_THAT(text.str(), ::testing::HasSubstr("state        stopped: device lost"));
  EXPECT_THAT(text.str(), ::testing::HasSubstr("000111 (MASTER), 16 frames"));
  EXPECT_THAT(text.str(), ::testing::HasSubstr("duration     0.50 s"));
  EXPECT_THAT(text.str(), ::testing::HasSubstr("rig calib.   none"));
  info.json = true;
  std::ostringstream json;
  ASSERT_TRUE(RunInfoImpl(info, json).ok());
  const nlohmann::json described = nlohmann::json::parse(json.str());
  EXPECT_EQ(described["kind"], "session");
  EXPECT_EQ(described["devices"][1]["frames"], 15);
  EXPECT_EQ(described["imu_samples"], 1);
  EXPECT_EQ(described["events"], 1);
  EXPECT_EQ(described["sets"], 1);
  EXPECT_EQ(described["fused_frames"], 1);
  EXPECT_EQ(described["has_rig_calibration"], false);
}

TEST_F(Commands, BadOptionsAreOneErrorNamingTheOption) {
  std::ostringstream out;
  FuseCommandOptions fuse;
  fuse.streams = Streams();
  fuse.calib = dir_ / "missing_calib.json";
  fuse.out_dir = dir_ / "fused";
  Status status = RunFuseImpl(fuse, out);
  EXPECT_FALSE(status.ok());
  EXPECT_THAT(status.message(), HasSubstr("missing_calib.json"));

  CalibrateCommandOptions calibrate;
  calibrate.streams = Streams();
  calibrate.out = dir_ / "calib.json";
  calibrate.sync.mode = "gps";
  status = RunCalibrateImpl(calibrate, out);
  EXPECT_EQ(status.code(), StatusCode::kInvalidArgument);
  EXPECT_THAT(status.message(), HasSubstr("--sync: unknown mode 'gps'"));

  calibrate.sync.mode = "auto";
  calibrate.depth_offsets = "sometimes";
  status = RunCalibrateImpl(calibrate, out);
  EXPECT_THAT(status.message(), HasSubstr("--depth-offsets: expected auto, on or off, got 'sometimes'"));

  EvalCommandOptions eval;
  eval.truth_dir = take_->path() / "truth";
  eval.fused = dir_;  // never read: the --streams check comes first
  eval.streams = Streams();
  eval.report = dir_ / "report.json";
  status = RunEvalImpl(eval, out);
  EXPECT_FALSE(status.ok());
  EXPECT_FALSE(fs::exists(eval.report));
  EXPECT_TRUE(out.str().empty()) << out.str();
}

TEST_F(Commands, AnOutputThatIsAnInputIsRefusedBeforeAnyWork) {
  std::ostringstream out;
  const std::vector<fs::path> streams = Streams();
  const StatusOr<std::string> before = ReadFileToString(streams[1]);
  ASSERT_TRUE(before.ok());
  CalibrateCommandOptions calibrate;
  calibrate.streams = streams;
  calibrate.out = streams[1];
  const Status status = RunCalibrateImpl(calibrate, out);
  EXPECT_FALSE(status.ok());
  EXPECT_THAT(status.message(), HasSubstr(streams[1].filename().string()));
  EXPECT_EQ(*ReadFileToString(streams[1]), *before);  // untouched
}

TEST_F(Commands, SimulateRefusesAFolderHoldingAnotherTakeUnlessForced) {
  // Another take's leftover: a fourth device the new take would not replace.
  fs::create_directories(dir_ / "take");
  { std::ofstream(dir_ / "take" / "device3_OTHER.kmbs") << "x"; }
  SimulateCommandOptions simulate;
  simulate.out_dir = dir_ / "take";
  simulate.duration_s = 1.0;
  std::ostringstream out;
  Status status = RunSimulateImpl(simulate, out);
  EXPECT_EQ(status.code(), StatusCode::kFailedPrecondition);
  EXPECT_THAT(status.message(), HasSubstr("device3_OTHER.kmbs"));
  EXPECT_THAT(status.message(), HasSubstr("--force"));
  EXPECT_FALSE(fs::exists(dir_ / "take" / "options.json"));

  simulate.force = true;
  status = RunSimulateImpl(simulate, out);
  ASSERT_TRUE(status.ok()) << status.ToString();
  EXPECT_FALSE(fs::exists(dir_ / "take" / "device3_OTHER.kmbs"));
  EXPECT_TRUE(fs::exists(dir_ / "take" / "options.json"));
}

TEST_F(Commands, SimulateListsThePresets) {
  SimulateCommandOptions simulate;
  simulate.list_presets = true;
  std::ostringstream out;
  ASSERT_TRUE(RunSimulateImpl(simulate, out).ok());
  EXPECT_THAT(out.str(), HasSubstr("default\n"));
  EXPECT_THAT(out.str(), HasSubstr("calibration_walk\n"));
}

}  // namespace
}  // namespace kinmocap
