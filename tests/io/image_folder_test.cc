#include "kinmocap/io/image_folder.h"

#include "kinmocap/calib/board.h"

#include <fstream>
#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <opencv2/imgcodecs.hpp>
#include <unistd.h>

namespace kinmocap {
namespace {

namespace fs = std::filesystem;
using ::testing::AllOf;
using ::testing::HasSubstr;

class ImageFolderTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() / ("kinmocap_image_folder_" + std::to_string(::getpid()) + "_" +
                                        ::testing::UnitTest::GetInstance()->current_test_info()->name());
    fs::remove_all(dir_);
    fs::create_directories(dir_);
  }
  void TearDown() override { fs::remove_all(dir_); }

  fs::path Folder(const std::string& name) {
    const fs::path folder = dir_ / name;
    fs::create_directories(folder);
    return folder;
  }
  static void Write(const fs::path& path, int width = 32, int height = 24, int value = 100) {
    ASSERT_TRUE(cv::imwrite(path.string(), cv::Mat(height, width, CV_8U, cv::Scalar(value))));
  }

  fs::path dir_;
};

TEST_F(ImageFolderTest, MatchesIdenticalNames) {
  const fs::path a = Folder("master"), b = Folder("sub1");
  for (const std::string name : {"frame2", "frame10", "frame1"}) {
    Write(a / (name + ".png"));
    Write(b / (name + ".jpg"));
  }
  std::ofstream(a / "notes.txt") << "ignored";
  const StatusOr<ImageFolderSet> set = ScanImageFolders({a, b});
  ASSERT_TRUE(set.ok()) << set.status().ToString();
  EXPECT_EQ(set->matching, ImageMatching::kName);
  ASSERT_EQ(set->views.size(), 3u);
  EXPECT_EQ(set->views[0].name, "frame1");  // numeric-aware order
  EXPECT_EQ(set->views[1].name, "frame2");
  EXPECT_EQ(set->views[2].name, "frame10");
  EXPECT_EQ(set->views[2].paths[0]->filename(), "frame10.png");
  EXPECT_EQ(set->views[2].paths[1]->filename(), "frame10.jpg");
  EXPECT_THAT(set->images_per_folder, ::testing::ElementsAre(3, 3));
  EXPECT_THAT(set->views_missing_per_folder, ::testing::ElementsAre(0, 0));
}

TEST_F(ImageFolderTest, MatchesTimestampsWithDeviceOffsetsAndDrops) {
  const fs::path master = Folder("master"), sub1 = Folder("sub1"), sub2 = Folder("sub2");
  for (int i = 0; i < 5; ++i) {
    const long long t = 1'000'000 + 33'333LL * i;
    Write(master / ("color_" + std::to_string(t) + ".png"));
    if (i != 2) Write(sub1 / ("color_" + std::to_string(t + 160) + ".png"));  // sub1 dropped frame 2
    Write(sub2 / ("color_" + std::to_string(t + 320) + ".png"));
  }
  Write(sub2 / "color_1500000.png");  // no partner: a view of its own
  const StatusOr<ImageFolderSet> set = ScanImageFolders({master, sub1, sub2});
  ASSERT_TRUE(set.ok()) << set.status().ToString();
  EXPECT_EQ(set->matching, ImageMatching::kTimestamp);
  ASSERT_EQ(set->views.size(), 6u);
  for (int i = 0; i < 5; ++i) {
    const ImageFolderView& view = set->views[i];
    ASSERT_TRUE(view.timestamp.has_value());
    EXPECT_EQ(view.timestamp->count(), 1'000'000 + 33'333LL * i);
    ASSERT_TRUE(view.paths[0].has_value());
    EXPECT_EQ(view.paths[1].has_value(), i != 2);
    ASSERT_TRUE(view.paths[2].has_value());
    EXPECT_EQ(view.paths[2]->filename(), "color_" + std::to_string(1'000'000 + 33'333LL * i + 320) + ".png");
  }
  EXPECT_FALSE(set->views[5].paths[0].has_value());
  EXPECT_THAT(set->views_missing_per_folder, ::testing::ElementsAre(1, 2, 0));
  // Nanosecond names.
  ImageFolderOptions ns;
  ns.matching = ImageMatching::kTimestamp;
  ns.timestamp_unit_us = 0.001;
  const fs::path nanos = Folder("nanos");
  Write(nanos / "1585000123456789.png");
  Write(nanos / "1585000156790000.png");
  const StatusOr<ImageFolderSet> ns_set = ScanImageFolders({nanos}, ns);
  ASSERT_TRUE(ns_set.ok());
  EXPECT_EQ(ns_set->views[0].timestamp->count(), 1585000123457);
}

TEST_F(ImageFolderTest, TimestampTiesGoToTheOlderViewAndTakenViewsAreSkipped) {
  const fs::path a = Folder("a"), b = Folder("b"), c = Folder("c");
  Write(a / "f_1050.png");  // view 1050, opened first
  Write(b / "f_1000.png");  // 50 away from 1050: a view of its own (opened second)
  Write(b / "f_1060.png");  // joins 1050
  Write(c / "f_1025.png");  // 25 from both 1000 and 1050: the older view (1050) takes it
  Write(c / "f_1030.png");  // 1050 holds c now: the nearest free view is 1000
  ImageFolderOptions options;
  options.matching = ImageMatching::kTimestamp;
  options.max_timestamp_difference = 30;
  const StatusOr<ImageFolderSet> set = ScanImageFolders({a, b, c}, options);
  ASSERT_TRUE(set.ok()) << set.status().ToString();
  ASSERT_EQ(set->views.size(), 2u);  // sorted by timestamp: 1000, 1050
  EXPECT_EQ(set->views[0].name, "f_1000");
  EXPECT_FALSE(set->views[0].paths[0].has_value());
  EXPECT_EQ(set->views[0].paths[1]->filename(), "f_1000.png");
  EXPECT_EQ(set->views[0].paths[2]->filename(), "f_1030.png");
  EXPECT_EQ(set->views[1].name, "f_1050");
  EXPECT_EQ(set->views[1].paths[1]->filename(), "f_1060.png");
  EXPECT_EQ(set->views[1].paths[2]->filename(), "f_1025.png");
}

TEST_F(ImageFolderTest, ErrorsNameTheFolderOrFile) {
  EXPECT_EQ(ScanImageFolders({}).status().code(), StatusCode::kInvalidArgument);
  const StatusOr<ImageFolderSet> missing = ScanImageFolders({dir_ / "nope"});
  EXPECT_EQ(missing.status().code(), StatusCode::kNotFound);
  EXPECT_THAT(missing.status().message(), HasSubstr("nope' does not exist"));
  const fs::path empty = Folder("empty");
  EXPECT_THAT(ScanImageFolders({empty}).status().message(), HasSubstr("no images"));
  const fs::path a = Folder("a");
  Write(a / "x1.png");
  EXPECT_THAT(ScanImageFolders({a, a}).status().message(), HasSubstr("given twice"));
  Write(a / "x1.jpg");
  EXPECT_THAT(ScanImageFolders({a}).status().message(), AllOf(HasSubstr("two images named 'x1'")));
  const fs::path b = Folder("b"), c = Folder("c");
  Write(b / "left.png");
  Write(c / "right.png");
  EXPECT_THAT(ScanImageFolders({b, c}).status().message(), HasSubstr("cannot match the image folders"));
}

TEST_F(ImageFolderTest, ReadImageNamesUnreadableAndWrongSizedFiles) {
  const fs::path folder = Folder("m");
  Write(folder / "ok.png", 64, 48);
  std::ofstream(folder / "broken.png") << "not a png";
  const StatusOr<cv::Mat> ok = ReadImage(folder / "ok.png", ImageSize{64, 48});
  ASSERT_TRUE(ok.ok());
  EXPECT_EQ(ok->type(), CV_8UC1);
  const StatusOr<cv::Mat> broken = ReadImage(folder / "broken.png");
  EXPECT_EQ(broken.status().code(), StatusCode::kDataLoss);
  EXPECT_THAT(broken.status().message(), HasSubstr("broken.png"));
  const StatusOr<cv::Mat> wrong = ReadImage(folder / "ok.png", ImageSize{1280, 720});
  EXPECT_EQ(wrong.status().code(), StatusCode::kInvalidArgument);
  EXPECT_THAT(wrong.status().message(),
              AllOf(HasSubstr("ok.png' is 64x48"), HasSubstr("1280x720 is expected")));
  EXPECT_EQ(ReadImage(folder / "gone.png").status().code(), StatusCode::kNotFound);
}

// Folders -> loader -> board detection, with a broken and a wrong-sized file.
TEST_F(ImageFolderTest, LoaderFeedsTheTargetCalibration) {
  const BoardSpec spec = *ParseBoardSpec("chessboard:9x6:20mm");
  const BoardDrawing drawing = DrawBoard(spec, 2.0, 20.0);
  cv::Mat canvas(drawing.image.rows + 60, drawing.image.cols + 60, CV_8U, cv::Scalar(255));
  drawing.image.copyTo(canvas(cv::Rect(30, 30, drawing.image.cols, drawing.image.rows)));
  const fs::path master = Folder("master"), sub = Folder("sub");
  for (int i = 0; i < 3; ++i) {
    ASSERT_TRUE(cv::imwrite((master / ("img_" + std::to_string(i) + ".png")).string(), canvas));
    if (i != 1) {
      ASSERT_TRUE(cv::imwrite((sub / ("img_" + std::to_string(i) + ".png")).string(), canvas));
    }
  }
  StatusOr<ImageFolderSet> set = ScanImageFolders({master, sub});
  ASSERT_TRUE(set.ok()) << set.status().ToString();
  ASSERT_EQ(set->views.size(), 3u);
  std::vector<TargetCamera> cameras(2);
  for (int d = 0; d < 2; ++d) {
    cameras[d].name = d == 0 ? "master" : "sub";
    cameras[d].intrinsics.width = canvas.cols;
    cameras[d].intrinsics.height = canvas.rows;
    cameras[d].intrinsics.fx = cameras[d].intrinsics.fy = 500.0;
    cameras[d].intrinsics.cx = canvas.cols / 2.0;
    cameras[d].intrinsics.cy = canvas.rows / 2.0;
  }
  const BoardDetector detector(spec);
  const StatusOr<BoardDetectionTable> table =
      DetectBoardsInViews(detector, cameras, 3, MakeImageFolderLoader(*set));
  ASSERT_TRUE(table.ok()) << table.status().ToString();
  EXPECT_TRUE((*table)[0][0].found);
  EXPECT_TRUE((*table)[0][1].found);
  EXPECT_FALSE((*table)[1][1].found);  // no image of sub in view 1
  EXPECT_EQ((*table)[1][1].message, "no image");
  EXPECT_THAT((*table)[2][1].source, HasSubstr("sub"));

  // A wrong-sized image: the error names the device and the file.
  ASSERT_TRUE(cv::imwrite((sub / "img_2.png").string(), cv::Mat(100, 100, CV_8U, cv::Scalar(0))));
  const StatusOr<BoardDetectionTable> sized =
      DetectBoardsInViews(detector, cameras, 3, MakeImageFolderLoader(*set));
  ASSERT_FALSE(sized.ok());
  EXPECT_THAT(sized.status().message(), AllOf(HasSubstr("device 'sub'"), HasSubstr("img_2.png' is 100x100")));
  // An unreadable image.
  std::ofstream(sub / "img_2.png", std::ios::trunc) << "garbage";
  const StatusOr<BoardDetectionTable> broken =
      DetectBoardsInViews(detector, cameras, 3, MakeImageFolderLoader(*set));
  ASSERT_FALSE(broken.ok());
  EXPECT_EQ(broken.status().code(), StatusCode::kDataLoss);
  EXPECT_THAT(broken.status().message(), AllOf(HasSubstr("device 'sub', view 2"), HasSubstr("img_2.png")));
}

}  // namespace
}  // namespace kinmocap
