#include "core/base/config.h"

#include <gtest/gtest.h>

#include "tests/testing.h"

namespace orthofuse {
namespace {

struct DemoOptions {
  double rate_hz = 5.0;  // (0, 100]
  int bands = 5;
  std::string mode = "auto";
  std::vector<double> coeffs;
  bool Check(std::string* reason) const {
    if (!(rate_hz > 0 && rate_hz <= 100)) {
      *reason = "rate_hz: must be in (0, 100] Hz, is " + std::to_string(rate_hz);
      return false;
    }
    return true;
  }
};

DemoOptions Load(const ConfigNode& root) {
  DemoOptions o;
  const ConfigNode s = root.Section("demo");
  s.Get("rate_hz", &o.rate_hz);
  s.Get("bands", &o.bands);
  s.Get("mode", &o.mode);
  s.Get("coeffs", &o.coeffs);
  s.Validate(o);
  return o;
}

std::string ErrorOf(const std::string& yaml) {
  try {
    const ConfigNode root = ConfigNode::LoadString(yaml, "test.yaml");
    Load(root);
    root.CheckNoUnknownKeys();
  } catch (const InputError& e) {
    return e.what();
  }
  return "";
}

TEST(Config, ReadsValuesAndKeepsDefaults) {
  const ConfigNode root =
      ConfigNode::LoadString("demo:\n  rate_hz: 10\n  coeffs: [1, -2.5]\n", "t.yaml");
  const DemoOptions o = Load(root);
  root.CheckNoUnknownKeys();
  EXPECT_DOUBLE_EQ(o.rate_hz, 10.0);
  EXPECT_EQ(o.bands, 5);
  EXPECT_EQ(o.mode, "auto");
  ASSERT_EQ(o.coeffs.size(), 2u);
  EXPECT_DOUBLE_EQ(o.coeffs[1], -2.5);
}

TEST(Config, UnknownKeyNamedWithLine) {
  EXPECT_EQ(ErrorOf("demo:\n  rate_hz: 10\n  bandz: 3\n"), "test.yaml:3: unknown key 'demo.bandz'");
  EXPECT_EQ(ErrorOf("demo: {}\nother:\n  x: 1\n"), "test.yaml:2: unknown key 'other'");
}

TEST(Config, WrongTypeNamedWithLineAndKey) {
  EXPECT_EQ(ErrorOf("demo:\n  bands: five\n"),
            "test.yaml:2: key 'demo.bands': expected an integer, got 'five'");
  EXPECT_EQ(ErrorOf("demo:\n  coeffs: 3\n"),
            "test.yaml:2: key 'demo.coeffs': expected a list of numbers, e.g. [0.1, -0.2]");
  EXPECT_EQ(ErrorOf("demo: 4\n"), "test.yaml:1: key 'demo': expected a mapping (a section of keys)");
}

TEST(Config, OutOfRangeNamedWithLineAndKey) {
  EXPECT_EQ(ErrorOf("demo:\n  mode: x\n  rate_hz: -1\n"),
            "test.yaml:3: key 'demo.rate_hz': must be in (0, 100] Hz, is -1.000000");
}

TEST(Config, SyntaxErrorNamesLine) {
  const std::string e = ErrorOf("demo:\n  rate_hz: [1, 2\n");
  EXPECT_NE(e.find("test.yaml:"), std::string::npos) << e;
  EXPECT_NE(e.find("YAML syntax error"), std::string::npos) << e;
}

TEST(Config, MissingFileNamed) {
  try {
    ConfigNode::LoadFile("/nonexistent/x.yaml");
    FAIL();
  } catch (const InputError& e) {
    EXPECT_EQ(std::string(e.what()), "/nonexistent/x.yaml: cannot open configuration file");
  }
}

}  // namespace
}  // namespace orthofuse

namespace orthofuse {
namespace {

TEST(Config, IgnoredSectionAcceptsAnything) {
  const ConfigNode root = ConfigNode::LoadString("demo: {}\nnotes:\n  a: 1\n  b: {c: 2}\n", "t.yaml");
  Load(root);
  root.Ignore("notes");
  EXPECT_NO_THROW(root.CheckNoUnknownKeys());
}

TEST(Config, ListOfStrings) {
  const ConfigNode root = ConfigNode::LoadString("formats: [csv, nmea]\nbad: 3\n", "t.yaml");
  std::vector<std::string> formats;
  root.Get("formats", &formats);
  EXPECT_EQ(formats, (std::vector<std::string>{"csv", "nmea"}));
  try {
    root.Get("bad", &formats);
    FAIL();
  } catch (const InputError& e) {
    EXPECT_EQ(std::string(e.what()), "t.yaml:2: key 'bad': expected a list of strings, e.g. [csv, nmea]");
  }
}

}  // namespace
}  // namespace orthofuse
