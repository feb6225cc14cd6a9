#include "kinmocap/util/status.h"

#include "kinmocap/util/check.h"

#include <gtest/gtest.h>

namespace kinmocap {
namespace {

StatusOr<int> Half(int x) {
  if (x % 2 != 0) return InvalidArgumentError("odd: " + std::to_string(x));
  return x / 2;
}

StatusOr<int> Quarter(int x) {
  KINMOCAP_ASSIGN_OR_RETURN(int half, Half(x));
  KINMOCAP_ASSIGN_OR_RETURN(int quarter, Half(half));
  return quarter;
}

TEST(Status, PropagatesFirstError) {
  EXPECT_EQ(*Quarter(8), 2);
  const StatusOr<int> bad = Quarter(6);
  ASSERT_FALSE(bad.ok());
  EXPECT_EQ(bad.status().code(), StatusCode::kInvalidArgument);
  EXPECT_EQ(bad.status().message(), "odd: 3");
  EXPECT_EQ(bad.status().WithPrefix("file.json").ToString(), "INVALID_ARGUMENT: file.json: odd: 3");
}

TEST(Status, OkStatusWithoutValueBecomesInternal) {
  const StatusOr<int> s = Status::Ok();
  EXPECT_FALSE(s.ok());
  EXPECT_EQ(s.status().code(), StatusCode::kInternal);
}

TEST(Check, ThrowsInvalidArgumentWithMessage) {
  EXPECT_NO_THROW(THROW_CHECK_GT(2, 1));
  try {
    THROW_CHECK_GT(1, 2, "fps must be positive");
    FAIL() << "no throw";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("fps must be positive"), std::string::npos);
    EXPECT_NE(std::string(e.what()).find("1 > 2"), std::string::npos);
  }
  EXPECT_THROW(THROW_CHECK(false), std::invalid_argument);
}

}  // namespace
}  // namespace kinmocap
