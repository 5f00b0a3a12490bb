#include "core/sources/frame_source_options.h"

#include <gtest/gtest.h>

#include <vector>

namespace orthofuse {
namespace {

std::string ErrorOf(const std::string& yaml) {
  try {
    FrameSourceOptions options;
    LoadFrameSourceOptions(ConfigNode::LoadString(yaml, "t.yaml").Section("frame_source"),
                           &options);
  } catch (const InputError& e) {
    return e.what();
  }
  return "";
}

// Indices taken by a selector over frames at 10 fps.
std::vector<int> Taken(const FrameSourceOptions& options, int n) {
  FrameSelector selector(options);
  std::vector<int> taken;
  for (int i = 0; i < n; ++i) {
    const auto d = selector.Consider(1000 * kNsPerSecond + i * kNsPerSecond / 10);
    if (d == FrameSelector::Decision::kStop) break;
    if (d == FrameSelector::Decision::kTake) {
      taken.push_back(i);
      selector.Yielded();
    }
  }
  return taken;
}

TEST(FrameSourceOptions, DefaultsAreValid) {
  std::string reason;
  EXPECT_TRUE(FrameSourceOptions().Check(&reason));
}

TEST(FrameSourceOptions, CheckNamesTheField) {
  std::string reason;
  FrameSourceOptions o;
  o.stride = 0;
  EXPECT_FALSE(o.Check(&reason));
  EXPECT_EQ(reason.rfind("stride: ", 0), 0u) << reason;
  o = FrameSourceOptions();
  o.start_s = 5;
  o.end_s = 5;
  EXPECT_FALSE(o.Check(&reason));
  EXPECT_EQ(reason.rfind("end_s: ", 0), 0u) << reason;
  o = FrameSourceOptions();
  o.max_frames = -1;
  EXPECT_FALSE(o.Check(&reason));
  EXPECT_EQ(reason.rfind("max_frames: ", 0), 0u) << reason;
}

TEST(FrameSourceOptions, LoadsFromYaml) {
  FrameSourceOptions o;
  LoadFrameSourceOptions(ConfigNode::LoadString("frame_source:\n  stride: 3\n  start_s: 1.5\n"
                                                "  end_s: 9\n  max_frames: 7\n",
                                                "t.yaml")
                             .Section("frame_source"),
                         &o);
  EXPECT_EQ(o.stride, 3);
  EXPECT_DOUBLE_EQ(o.start_s, 1.5);
  EXPECT_DOUBLE_EQ(o.end_s, 9.0);
  EXPECT_EQ(o.max_frames, 7);
  const std::string error = ErrorOf("frame_source:\n  start_s: 2\n  stride: -1\n");
  EXPECT_NE(error.find("t.yaml:3"), std::string::npos) << error;
  EXPECT_NE(error.find("stride"), std::string::npos) << error;
}

TEST(FrameSelector, WindowStrideAndLimit) {
  EXPECT_EQ(Taken(FrameSourceOptions(), 5), (std::vector<int>{0, 1, 2, 3, 4}));
  FrameSourceOptions o;
  o.stride = 3;
  o.start_s = 0.2;  // from frame 2
  o.end_s = 1.0;    // up to frame 9
  EXPECT_EQ(Taken(o, 20), (std::vector<int>{2, 5, 8}));
  o.max_frames = 2;
  EXPECT_EQ(Taken(o, 20), (std::vector<int>{2, 5}));
}

}  // namespace
}  // namespace orthofuse
