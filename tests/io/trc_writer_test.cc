#include "kinmocap/io/trc_writer.h"

#include <gtest/gtest.h>
#include <sstream>

namespace kinmocap {
namespace {

std::vector<std::string> SplitTabs(const std::string& line) {
  std::vector<std::string> cells;
  std::string cell;
  std::istringstream in(line);
  while (std::getline(in, cell, '\t')) cells.push_back(cell);
  if (!line.empty() && line.back() == '\t') cells.emplace_back();
  return cells;
}

TEST(TrcWriterTest, TheLayoutIsOpenSims) {
  TrcData data;
  data.rate_hz = 30.0;
  data.marker_names = {"PELVIS", "NECK"};
  data.frames = {{Eigen::Vector3d(1.0, 2.0, 3.0), Eigen::Vector3d(4.0, 5.5, -6.25)},
                 {Eigen::Vector3d(7.0, 8.0, 9.0), std::nullopt}};
  const std::string text = TrcToText(data, "walk.trc");
  std::istringstream in(text);
  std::vector<std::string> lines;
  for (std::string line; std::getline(in, line);) lines.push_back(line);
  ASSERT_EQ(lines.size(), 8u);
  EXPECT_EQ(lines[0], "PathFileType\t4\t(X/Y/Z)\twalk.trc");
  EXPECT_EQ(
      lines[1],
      "DataRate\tCameraRate\tNumFrames\tNumMarkers\tUnits\tOrigDataRate\tOrigDataStartFrame\tOrigNumFrames");
  EXPECT_EQ(lines[2], "30.00\t30.00\t2\t2\tmm\t30.00\t1\t2");
  EXPECT_EQ(lines[3], "Frame#\tTime\tPELVIS\t\t\tNECK\t\t");
  EXPECT_EQ(lines[4], "\t\tX1\tY1\tZ1\tX2\tY2\tZ2");
  EXPECT_EQ(lines[5], "");  // OpenSim's files have this empty line before the data
  EXPECT_EQ(lines[6], "1\t0.000000\t1.000\t2.000\t3.000\t4.000\t5.500\t-6.250");
  const std::vector<std::string> second = SplitTabs(lines[7]);
  ASSERT_EQ(second.size(), 8u);  // frame, time, 2 x 3 coordinates: the missing marker's cells are empty
  EXPECT_EQ(second[1], "0.033333");
  EXPECT_EQ(second[5], "");
  EXPECT_EQ(second[7], "");
}

TEST(TrcWriterTest, TheSameMarkersAsCsv) {
  TrcData data;
  data.rate_hz = 50.0;
  data.marker_names = {"PELVIS", "NECK"};
  data.frames = {{Eigen::Vector3d(1.0, 2.0, 3.0), std::nullopt},
                 {Eigen::Vector3d(-0.0, 8.0, 9.0006), std::nullopt}};
  EXPECT_EQ(MarkersToCsv(data),
            "frame,time_s,PELVIS_x,PELVIS_y,PELVIS_z,NECK_x,NECK_y,NECK_z\n"
            "1,0.000000,1.000,2.000,3.000,,,\n"
            "2,0.020000,0.000,8.000,9.001,,,\n");
  data.marker_names[1] = "NE,CK";
  EXPECT_FALSE(WriteMarkersCsvFile(::testing::TempDir() + "/markers.csv", data).ok());
}

TEST(TrcWriterTest, BadDataIsRejected) {
  TrcData data;
  data.marker_names = {"A"};
  data.frames = {{Eigen::Vector3d::Zero()}};
  EXPECT_TRUE(ValidateTrcData(data).ok());
  data.rate_hz = 0.0;
  EXPECT_FALSE(ValidateTrcData(data).ok());
  data.rate_hz = 30.0;
  data.marker_names = {"A\tB"};
  EXPECT_FALSE(ValidateTrcData(data).ok());
  data.marker_names = {"A", "B"};
  const Status status = ValidateTrcData(data);
  ASSERT_FALSE(status.ok());
  EXPECT_NE(status.message().find("frame 1 has 1 markers, expected 2"), std::string::npos)
      << status.message();
  data.frames = {{Eigen::Vector3d(NAN, 0, 0), std::nullopt}};
  EXPECT_FALSE(ValidateTrcData(data).ok());
}

}  // namespace
}  // namespace kinmocap
