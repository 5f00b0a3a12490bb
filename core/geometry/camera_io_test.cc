#include "core/geometry/camera_io.h"

#include <gtest/gtest.h>

#include <cstdlib>
#include <filesystem>
#include <string>

#include "tests/testing.h"

namespace orthofuse {
namespace {

const char kBrown[] =
    "name: test cam\n"
    "notes: made up\n"
    "model: brown_conrady\n"
    "width: 1920\n"
    "height: 1080\n"
    "fx: 1400.5\n"
    "fy: 1399\n"
    "cx: 960.25\n"
    "cy: 539.5\n"
    "distortion: [-0.2, 0.05, 0.001, -0.0005, 0.0]\n";

Camera Parse(const std::string& yaml) {
  return ParseCamera(ConfigNode::LoadString(yaml, "cam.yaml"));
}

std::string ErrorOf(const std::string& yaml) {
  try {
    Parse(yaml);
  } catch (const InputError& e) {
    return e.what();
  }
  return "(no error)";
}

// kBrown with line `line` (1-based) replaced by `text` (empty: removed).
std::string WithLine(int line, const std::string& text) {
  std::string yaml = kBrown, out;
  int n = 0;
  size_t start = 0;
  while (start < yaml.size()) {
    const size_t end = yaml.find('\n', start);
    ++n;
    out += n == line ? (text.empty() ? "" : text + "\n") : yaml.substr(start, end - start + 1);
    start = end + 1;
  }
  return out;
}

TEST(CameraIo, ParsesEveryField) {
  const Camera cam = Parse(kBrown);
  EXPECT_EQ(cam.model(), CameraModel::kBrownConrady);
  EXPECT_EQ(cam.width(), 1920);
  EXPECT_EQ(cam.height(), 1080);
  EXPECT_DOUBLE_EQ(cam.fx(), 1400.5);
  EXPECT_DOUBLE_EQ(cam.fy(), 1399.0);
  EXPECT_DOUBLE_EQ(cam.cx(), 960.25);
  EXPECT_DOUBLE_EQ(cam.cy(), 539.5);
  ASSERT_EQ(cam.distortion().size(), 5u);
  EXPECT_DOUBLE_EQ(cam.distortion()[3], -0.0005);
  EXPECT_EQ(cam.name(), "test cam");
  EXPECT_EQ(cam.notes(), "made up");
}

TEST(CameraIo, ModelInferredWhenAbsent) {
  EXPECT_EQ(Parse(WithLine(3, "")).model(), CameraModel::kBrownConrady);
  const Camera pin = Parse("width: 960\nheight: 540\nfx: 610\nfy: 610\ncx: 480\ncy: 270\n");
  EXPECT_EQ(pin.model(), CameraModel::kPinhole);
  EXPECT_TRUE(pin.distortion().empty());
  EXPECT_EQ(ErrorOf("width: 960\nheight: 540\nfx: 610\nfy: 610\ncx: 480\ncy: 270\n"
                    "distortion: [0, 0, 0, 0]\n"),
            "cam.yaml: key 'model': is required with 4 distortion coefficients (pinhole, "
            "brown_conrady or fisheye)");
}

TEST(CameraIo, ErrorsNameFileLineAndKey) {
  EXPECT_EQ(ErrorOf(kBrown + std::string("focal: 3\n")), "cam.yaml:11: unknown key 'focal'");
  EXPECT_EQ(ErrorOf(WithLine(3, "model: kannala")),
            "cam.yaml:3: key 'model': must be pinhole, brown_conrady or fisheye, got 'kannala'");
  EXPECT_EQ(ErrorOf(WithLine(4, "width: wide")),
            "cam.yaml:4: key 'width': expected an integer, got 'wide'");
  EXPECT_EQ(ErrorOf(WithLine(4, "width: 1920.5")),
            "cam.yaml:4: key 'width': expected an integer, got '1920.5'");
  EXPECT_EQ(ErrorOf(WithLine(4, "width: 0")), "cam.yaml:4: key 'width': must be > 0 pixels, is 0");
  EXPECT_EQ(ErrorOf(WithLine(5, "height: -2")),
            "cam.yaml:5: key 'height': must be > 0 pixels, is -2");
  EXPECT_EQ(ErrorOf(WithLine(6, "fx: 0")), "cam.yaml:6: key 'fx': must be > 0 pixels, is 0");
  EXPECT_EQ(ErrorOf(WithLine(7, "fy: [1]")), "cam.yaml:7: key 'fy': expected a number");
  EXPECT_EQ(ErrorOf(WithLine(8, "cx: 5000")),
            "cam.yaml:8: key 'cx': must be inside the image [-0.5, 1919.5], is 5000");
  EXPECT_EQ(ErrorOf(WithLine(9, "")), "cam.yaml: key 'cy': is required");
  EXPECT_EQ(ErrorOf(WithLine(10, "distortion: [0.1, 0.2, 0.3, 0.4]")),
            "cam.yaml:10: key 'distortion': model brown_conrady takes 5 coefficients [k1, k2, "
            "p1, p2, k3], got 4");
  EXPECT_EQ(ErrorOf(WithLine(10, "distortion: [0.1, x, 0, 0, 0]")),
            "cam.yaml:10: key 'distortion': expected a list of numbers; 'x' is not a number");
  EXPECT_EQ(ErrorOf(WithLine(10, "")),
            "cam.yaml:3: key 'model': model brown_conrady takes 5 coefficients [k1, k2, p1, p2, "
            "k3], got 0");
  EXPECT_EQ(ErrorOf(WithLine(3, "model: pinhole")),
            "cam.yaml:10: key 'distortion': model pinhole takes no coefficients (omit the key), "
            "got 5");
  EXPECT_EQ(ErrorOf(WithLine(3, "model: fisheye")),
            "cam.yaml:10: key 'distortion': model fisheye takes 4 coefficients [k1, k2, k3, "
            "k4], got 5");
  const std::string fold = ErrorOf(WithLine(10, "distortion: [-0.9, 0, 0, 0, 0]"));
  EXPECT_EQ(fold.rfind("cam.yaml:10: key 'distortion': not invertible inside the image", 0), 0u)
      << fold;
  EXPECT_EQ(ErrorOf("- 1\n- 2\n"), "cam.yaml: the top level must be a mapping of sections");
}

TEST(CameraIo, ParsesASection) {
  const ConfigNode root = ConfigNode::LoadString(
      "camera:\n  model: pinhole\n  width: 960\n  height: 540\n  fx: 610\n  fy: 610\n"
      "  cx: 480\n  cy: 270\n  bogus: 1\n",
      "flight.yaml");
  try {
    ParseCamera(root.Section("camera"));
    FAIL() << "expected an error";
  } catch (const InputError& e) {
    EXPECT_STREQ(e.what(), "flight.yaml:9: unknown key 'camera.bogus'");
  }
}

TEST(CameraIo, WriteLoadRoundTripIsExact) {
  const std::string dir = testing::MakeTempDir("camera_io");
  for (const Camera& cam : {Parse(kBrown),
                            Camera::Fisheye(1920, 1080, 820.123456789012, 821.0, 959.0, 541.0,
                                            {0.05, -0.02, 0.004, -0.0005}),
                            Camera::Pinhole(960, 540, 610.0 / 3.0, 610.0, 480.0, 270.0)}) {
    const std::string path = dir + "/cam.yaml";
    WriteCameraYaml(cam, path);
    const Camera back = LoadCameraYaml(path);
    EXPECT_EQ(back.model(), cam.model());
    EXPECT_EQ(back.width(), cam.width());
    EXPECT_EQ(back.height(), cam.height());
    EXPECT_EQ(back.fx(), cam.fx());
    EXPECT_EQ(back.fy(), cam.fy());
    EXPECT_EQ(back.cx(), cam.cx());
    EXPECT_EQ(back.cy(), cam.cy());
    EXPECT_EQ(back.distortion(), cam.distortion());
    EXPECT_EQ(back.name(), cam.name());
    EXPECT_EQ(back.notes(), cam.notes());
  }
  EXPECT_THROW(WriteCameraYaml(Parse(kBrown), dir + "/no/such/dir/cam.yaml"), InputError);
  EXPECT_THROW(LoadCameraYaml(dir + "/missing.yaml"), InputError);
}

// Every profile shipped in config/cameras must load and pass Check.
TEST(CameraIo, ShippedProfilesLoad) {
  const char* source = std::getenv("ORTHOFUSE_SOURCE_DIR");
  ASSERT_NE(source, nullptr) << "ORTHOFUSE_SOURCE_DIR is not set (ctest sets it)";
  const std::filesystem::path dir = std::filesystem::path(source) / "config" / "cameras";
  int count = 0;
  for (const auto& entry : std::filesystem::directory_iterator(dir)) {
    if (entry.path().extension() != ".yaml") continue;
    SCOPED_TRACE(entry.path().string());
    const Camera cam = LoadCameraYaml(entry.path().string());  // throws on any error
    std::string reason;
    EXPECT_TRUE(cam.Check(&reason)) << reason;
    EXPECT_FALSE(cam.name().empty());
    EXPECT_FALSE(cam.notes().empty());
    ++count;
  }
  EXPECT_GE(count, 5);
}

TEST(CameraIo, ShippedProfileNumbers) {
  const char* source = std::getenv("ORTHOFUSE_SOURCE_DIR");
  ASSERT_NE(source, nullptr);
  const std::string dir = std::string(source) + "/config/cameras/";
  const Camera village = LoadCameraYaml(dir + "phantom3_village_960x540.yaml");
  EXPECT_EQ(village.model(), CameraModel::kPinhole);
  EXPECT_EQ(village.width(), 960);
  EXPECT_DOUBLE_EQ(village.fx(), 610.0);
  EXPECT_DOUBLE_EQ(village.cx(), 480.0);
  EXPECT_DOUBLE_EQ(village.cy(), 270.0);
  // Brighton: 2000x1125 is the 4000x2250 16:9 crop of the 4000x3000 stills, halved.
  const Camera still = LoadCameraYaml(dir + "dji_fc300s.yaml");
  const Camera brighton = LoadCameraYaml(dir + "dji_fc300s_2000x1125.yaml");
  const Camera derived = still.Cropped(0, 375, 4000, 2250).Scaled(2000, 1125);
  EXPECT_EQ(brighton.width(), 2000);
  EXPECT_EQ(brighton.height(), 1125);
  EXPECT_NEAR(brighton.fx(), derived.fx(), 1e-9);
  EXPECT_NEAR(brighton.fy(), derived.fy(), 1e-9);
  EXPECT_NEAR(brighton.cx(), derived.cx(), 1e-9);
  EXPECT_NEAR(brighton.cy(), derived.cy(), 1e-9);
  EXPECT_NEAR(still.fx(), 3.61 / 6.17 * 4000.0, 0.01);  // focal 3.61 mm on a 6.17 mm sensor
}

}  // namespace
}  // namespace orthofuse
