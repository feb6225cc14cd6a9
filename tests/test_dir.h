// File: test_dir.h
// -----------------------------------------------------------------------------
// A fresh, empty folder for one test, removed with everything in it when the
// test ends: <tmp>/kinmocap_<tag>_<pid>_<test name>, so parallel test processes
// (ctest -j) and the tests of one binary never share files.
//
// Example:
//   TestDir dir("commands");          // in SetUp, or as a fixture member
//   WriteBodyStream(dir.path() / "device0.kmbs", stream);
#pragma once

#include <filesystem>
#include <gtest/gtest.h>
#include <string>
#include <unistd.h>

namespace kinmocap {

class TestDir {
 public:
  explicit TestDir(const std::string& tag) {
    const ::testing::TestInfo* info = ::testing::UnitTest::GetInstance()->current_test_info();
    const std::string test = info != nullptr ? info->name() : "suite";
    path_ = std::filesystem::temp_directory_path() /
            ("kinmocap_" + tag + "_" + std::to_string(::getpid()) + "_" + test);
    std::filesystem::remove_all(path_);
    std::filesystem::create_directories(path_);
  }
  ~TestDir() {
    std::error_code ignored;
    std::filesystem::remove_all(path_, ignored);
  }
  TestDir(const TestDir&) = delete;
  TestDir& operator=(const TestDir&) = delete;

  const std::filesystem::path& path() const { return path_; }

 private:
  std::filesystem::path path_;
};

}  // namespace kinmocap
