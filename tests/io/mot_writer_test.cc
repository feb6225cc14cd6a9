#include "kinmocap/io/mot_writer.h"

#include <gtest/gtest.h>

namespace kinmocap {
namespace {

TEST(MotWriterTest, TheLayoutIsOpenSimsStorage) {
  MotData data;
  data.name = "kinmocap clinical joint angles";
  data.column_names = {"knee_flexion_left", "hip_flexion_left"};
  data.time_s = {0.0, 1.0 / 30.0};
  data.rows = {{12.3456, -0.5}, {std::nullopt, 90.0}};
  EXPECT_EQ(MotToText(data),
            "kinmocap clinical joint angles\nversion=1\nnRows=2\nnColumns=3\ninDegrees=yes\nendheader\n"
            "time\tknee_flexion_left\thip_flexion_left\n"
            "0.000000\t12.346\t-0.500\n"
            "0.033333\tNaN\t90.000\n");
}

TEST(MotWriterTest, BadDataIsRejected) {
  MotData data;
  data.column_names = {"a"};
  data.time_s = {0.0, 0.1};
  data.rows = {{1.0}, {2.0}};
  EXPECT_TRUE(ValidateMotData(data).ok());
  data.time_s = {0.2, 0.1};
  EXPECT_FALSE(ValidateMotData(data).ok());
  data.time_s = {0.0};
  EXPECT_FALSE(ValidateMotData(data).ok());
  data.time_s = {0.0, 0.1};
  data.rows[1].push_back(3.0);
  const Status status = ValidateMotData(data);
  ASSERT_FALSE(status.ok());
  EXPECT_NE(status.message().find("row 2 has 2 values, expected 1"), std::string::npos) << status.message();
  data.rows[1].pop_back();
  data.column_names = {"a\tb"};
  EXPECT_FALSE(ValidateMotData(data).ok());
  data.column_names = {};
  EXPECT_FALSE(ValidateMotData(data).ok());
}

}  // namespace
}  // namespace kinmocap
