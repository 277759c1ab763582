// Replays the fuzzing inputs (test/fuzz/regressions/<target>/, the crash inputs the
// harnesses found, and the seed corpus that tools/fuzz.sh starts from) through the same
// entry points as the harnesses (test/fuzz/fuzz_inputs.h), in the normal build: every
// regression input must give the documented error (or load, for the few of kAccepted),
// and the real seeds must load.
#include <gtest/gtest.h>
#include <unistd.h>

#include <algorithm>
#include <boost/make_shared.hpp>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <set>
#include <string>
#include <vector>

#include "fuzz_inputs.h"
#include "satloc/maps/map_bundle.h"
#include "satloc/maps/map_error.h"

namespace fs = std::filesystem;
using satloc::fuzz::ImageNode;

namespace {

std::vector<uint8_t> readBytes(const fs::path& file) {
  std::ifstream in(file, std::ios::binary);
  return {std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
}

std::vector<fs::path> filesIn(const fs::path& dir) {
  std::vector<fs::path> files;
  if (fs::is_directory(dir))
    for (const auto& e : fs::directory_iterator(dir)) files.push_back(e.path());
  std::sort(files.begin(), files.end());
  return files;
}

const fs::path kRegressions = fs::path(SATLOC_SOURCE_DIR) / "test/fuzz/regressions";

/// The seed corpus, made once by test/fuzz/make_seeds.py from the shared data.
const fs::path& seeds() {
  static const fs::path dir = [] {
    const fs::path out = fs::temp_directory_path() / ("satloc_fuzz_seeds." + std::to_string(getpid()));
    const std::string cmd = "/usr/bin/python3 '" + std::string(SATLOC_SOURCE_DIR) +
                            "/test/fuzz/make_seeds.py' --shared '" + SATLOC_SHARED_DATA + "' --out '" +
                            out.string() + "'";
    EXPECT_EQ(std::system(cmd.c_str()), 0) << cmd;
    return out;
  }();
  return dir;
}

// The outcome of one input: "ok", "error: <what()>" for the documented error type, or the
// test fails on anything else (an exception of another type escapes).
std::string mapBundle(const std::vector<uint8_t>& in) {
  const fs::path dir = fs::temp_directory_path() / ("satloc_fuzz_bundle." + std::to_string(getpid()));
  fs::create_directories(dir);
  satloc::fuzz::writeBundleFiles(dir, in.data(), in.size());
  satloc::maps::MapBundleOptions options;
  options.max_image_side = satloc::fuzz::kMapBundleMaxSide;
  try {
    satloc::maps::loadMapBundle(dir.string(), options);
    return "ok";
  } catch (const satloc::maps::MapError& e) {
    return std::string("error: ") + e.what();
  }
}

std::string cloudMsg(const std::vector<uint8_t>& in) {
  try {
    satloc::fuzz::convertCloud(satloc::fuzz::cloudFromBytes(in.data(), in.size()));
    return "ok";
  } catch (const std::runtime_error& e) {
    return std::string("error: ") + e.what();
  }
}

std::string imageMsg(const std::vector<uint8_t>& in) {
  ImageNode node;
  const auto msg = boost::make_shared<sensor_msgs::Image>(satloc::fuzz::imageFromBytes(in.data(), in.size(), &node));
  try {
    satloc::fuzz::convertImage(msg, node);
    return "ok";
  } catch (const satloc::ImageMsgError& e) {
    return std::string("error: ") + e.what();
  }
}

// Regression inputs that are valid once fixed (the crash was on input that should load):
// empty clouds, whose conversion reached past an empty data vector or looped over 2^32
// empty rows. A normal build cannot see those two bugs come back (only the sanitizers and
// libFuzzer's timeout of tools/fuzz.sh do); here they must load, as empty clouds.
const std::set<std::string> kAccepted = {"empty_cloud_ubsan_null_data", "zero_width_4g_rows_hang"};

void replayRegressions(const std::string& target, std::string (*run)(const std::vector<uint8_t>&)) {
  const std::vector<fs::path> files = filesIn(kRegressions / target);
  ASSERT_FALSE(files.empty()) << "no regression inputs in " << kRegressions / target;
  for (const auto& f : files) {
    const std::string outcome = run(readBytes(f));
    if (kAccepted.count(f.filename().string())) {
      EXPECT_EQ(outcome, "ok") << f;
      continue;
    }
    EXPECT_EQ(outcome.rfind("error: ", 0), 0u) << f << " was accepted; it must be refused";
    EXPECT_GT(outcome.size(), 12u) << f << ": the error says nothing";
  }
}

void replaySeeds(const std::string& target, std::string (*run)(const std::vector<uint8_t>&),
                 int min_ok) {
  const std::vector<fs::path> files = filesIn(seeds() / target);
  ASSERT_FALSE(files.empty()) << "no seeds in " << seeds() / target;
  int ok = 0;
  for (const auto& f : files) ok += run(readBytes(f)) == "ok";
  EXPECT_GE(ok, min_ok) << target << ": only " << ok << " of " << files.size() << " real seeds load";
}

}  // namespace

TEST(FuzzRegressions, MapBundle) { replayRegressions("map_bundle", mapBundle); }
TEST(FuzzRegressions, CloudMsg) { replayRegressions("cloud_msg", cloudMsg); }
TEST(FuzzRegressions, ImageMsg) { replayRegressions("image_msg", imageMsg); }

// The seeds are real data: the valid ones must still load (a fix must not refuse them).
TEST(FuzzSeeds, MapBundle) { replaySeeds("map_bundle", mapBundle, 5); }
TEST(FuzzSeeds, CloudMsg) { replaySeeds("cloud_msg", cloudMsg, 5); }
TEST(FuzzSeeds, ImageMsg) { replaySeeds("image_msg", imageMsg, 7); }

// Known answers of the fixed checks, beyond the saved inputs.
TEST(ImageMsgChecks, NamesWhatIsWrong) {
  sensor_msgs::Image m;
  m.encoding = "bgr8";
  m.width = 4;
  m.height = 2;
  m.step = 12;
  m.data.assign(24, 7);
  EXPECT_EQ(satloc::imageProblem(m, satloc::kStereoDepthEncodings), "");
  m.data.resize(23);
  EXPECT_EQ(satloc::imageProblem(m, satloc::kStereoDepthEncodings), "data has 23 bytes, not step x height (12 x 2)");
  m.step = 11;
  EXPECT_EQ(satloc::imageProblem(m, satloc::kStereoDepthEncodings),
            "step 11 is less than width x bytes per pixel (4 x 3)");
  // 65536 x 65536 wraps to 0 in 32 bits: an empty data vector must not pass.
  m.width = 16384;
  m.height = 65536;
  m.step = 65536;
  m.data.clear();
  EXPECT_NE(satloc::imageProblem(m, satloc::kStereoDepthEncodings), "");
  m.encoding = "16UC1";
  EXPECT_EQ(satloc::imageProblem(m, satloc::kStereoDepthEncodings).rfind("unsupported encoding '16UC1'", 0), 0u);
}

TEST(CloudMsgChecks, PaddedRowsAndFieldBounds) {
  // 2 rows of 1 point (x y z float32, 12 bytes), each row padded to 16 bytes.
  sensor_msgs::PointCloud2 m;
  for (const char* n : {"x", "y", "z"}) {
    sensor_msgs::PointField f;
    f.name = n;
    f.offset = static_cast<uint32_t>(4 * m.fields.size());
    f.datatype = sensor_msgs::PointField::FLOAT32;
    f.count = 1;
    m.fields.push_back(f);
  }
  m.width = 1;
  m.height = 2;
  m.point_step = 12;
  m.row_step = 16;
  const float rows[8] = {1, 2, 3, -1, 4, 5, 6, -1};
  m.data.resize(sizeof(rows));
  std::memcpy(m.data.data(), rows, sizeof(rows));
  const satloc::stereo::PointCloud c = satloc::fromPointCloud2(m);
  ASSERT_EQ(c.size(), 2u);
  EXPECT_EQ(c.xyz[1], cv::Point3f(4, 5, 6));  // from the second row, not from the padding
  m.fields[2].offset = 10;                     // z would straddle the point's end
  EXPECT_THROW(satloc::fromPointCloud2(m), std::runtime_error);
}
