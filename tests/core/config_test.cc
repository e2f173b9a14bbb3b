#include "stride/core/config.h"

#include <gtest/gtest.h>

#include <functional>
#include <string>
#include <vector>

#include "stride/core/error.h"
#include "test_util.h"

namespace stride {
namespace {

TEST(Config, ReadsValuesAndKeepsDefaults) {
  const Config c =
      Config::FromString("a: 1.5\nn: 3\nflag: true\nname: x\nlist: [1, 2]\n", "t.yaml");
  double a = 0, missing = 7;
  int n = 0;
  bool flag = false;
  std::string name;
  std::array<double, 2> list{};
  c.Read("a", &a, 0, 2);
  c.Read("missing", &missing);
  c.Read("n", &n, 0, 10);
  c.Read("flag", &flag);
  c.Read("name", &name);
  c.Read("list", &list);
  EXPECT_EQ(a, 1.5);
  EXPECT_EQ(missing, 7);
  EXPECT_EQ(n, 3);
  EXPECT_TRUE(flag);
  EXPECT_EQ(name, "x");
  EXPECT_EQ(list[1], 2);
  EXPECT_NO_THROW(c.RejectUnknownKeys());
}

TEST(Config, UnknownKeyNamesFileAndPath) {
  const Config c = Config::FromString("outer:\n  good: 1\n  typo: 2\n", "cfg.yaml");
  const Config outer = c.Child("outer");
  double good = 0;
  outer.Read("good", &good);
  const std::string msg = testing::ErrorOf([&] { outer.RejectUnknownKeys(); });
  EXPECT_NE(msg.find("cfg.yaml"), std::string::npos) << msg;
  EXPECT_NE(msg.find("outer.typo"), std::string::npos) << msg;
  EXPECT_NE(msg.find("line 3"), std::string::npos) << msg;
}

TEST(Config, AKeyThatIsNotANameIsAnInputErrorNamingThePath) {
  // YAML allows a list or a mapping as a key; yaml-cpp's conversion of one
  // to a string threw its own exception (found by fuzz/yaml_fuzz.cc).
  for (const std::string text : {"outer:\n  ? [a, b]\n  : 1\n", "outer:\n  ? {a: 1}\n  : 2\n"}) {
    const Config outer = Config::FromString(text, "cfg.yaml").Child("outer");
    for (const auto& f : std::vector<std::function<void()>>{[&] { outer.Keys(); },
                                                            [&] { outer.RejectUnknownKeys(); }}) {
      const std::string msg = testing::ErrorOf(f);
      EXPECT_NE(msg.find("cfg.yaml: outer: expected a name as key"), std::string::npos) << msg;
      EXPECT_NE(msg.find("line 2"), std::string::npos) << msg;
    }
  }
}

TEST(Config, WrongTypeAndOutOfRangeNameKeyAndExpectation) {
  const Config c = Config::FromString("s:\n  v: high\n  w: 5\n  i: 1.5\n  b: 1\n", "c.yaml");
  const Config s = c.Child("s");
  double v = 0, w = 0;
  int i = 0;
  bool b = false;
  std::string msg = testing::ErrorOf([&] { s.Read("v", &v, 0, 1); });
  EXPECT_NE(msg.find("c.yaml: s.v: expected a number in [0, 1], got 'high'"), std::string::npos)
      << msg;
  msg = testing::ErrorOf([&] { s.Read("w", &w, 0, 1); });
  EXPECT_NE(msg.find("s.w"), std::string::npos) << msg;
  EXPECT_NE(msg.find("got '5'"), std::string::npos) << msg;
  msg = testing::ErrorOf([&] { s.Read("i", &i); });
  EXPECT_NE(msg.find("expected an integer"), std::string::npos) << msg;
  msg = testing::ErrorOf([&] { s.Read("b", &b); });
  EXPECT_NE(msg.find("expected true or false"), std::string::npos) << msg;
}

TEST(Config, ListItemsAndChoicesAreChecked) {
  const Config c = Config::FromString("r: [0.1, x]\nt: [a, z]\nk: q\nshort: [1]\n", "c.yaml");
  std::array<double, 2> r{};
  std::vector<std::string> t;
  std::string k = "a";
  std::array<double, 2> shortlist{};
  EXPECT_NE(testing::ErrorOf([&] { c.Read("r", &r); }).find("r[1]"), std::string::npos);
  EXPECT_NE(testing::ErrorOf([&] {
              c.ReadStringList("t", &t, {"a", "b"});
            }).find("t[1]: expected one of a, b"),
            std::string::npos);
  EXPECT_NE(testing::ErrorOf([&] {
              c.ReadChoice("k", &k, {"a", "b"});
            }).find("expected one of a, b"),
            std::string::npos);
  EXPECT_NE(testing::ErrorOf([&] { c.Read("short", &shortlist); }).find("a list of 2 numbers"),
            std::string::npos);
}

TEST(Config, MalformedYamlAndMissingFileAreInputErrors) {
  EXPECT_NE(testing::ErrorOf([] {
              Config::FromString("a: [1, 2\n", "bad.yaml");
            }).find("bad.yaml: invalid YAML"),
            std::string::npos);
  EXPECT_NE(testing::ErrorOf([] {
              Config::FromString("- 1\n- 2\n", "list.yaml");
            }).find("expected a mapping"),
            std::string::npos);
  EXPECT_NE(testing::ErrorOf([] { Config::LoadFile("/nonexistent/x.yaml"); }).find("cannot read"),
            std::string::npos);
}

TEST(Config, NanAndInfAreNotNumbers) {
  const Config c = Config::FromString("a: .nan\nb: .inf\n", "c.yaml");
  double a = 0, b = 0;
  EXPECT_THROW(c.Read("a", &a), InputError);
  EXPECT_THROW(c.Read("b", &b), InputError);
}

TEST(Config, ChildListGivesIndexedPaths) {
  const Config c = Config::FromString("legs:\n  - {name: lf}\n  - {name: rf, typo: 1}\n", "r.yaml");
  const auto legs = c.ChildList("legs");
  ASSERT_EQ(legs.size(), 2u);
  std::string name;
  legs[1].Read("name", &name);
  const std::string msg = testing::ErrorOf([&] { legs[1].RejectUnknownKeys(); });
  EXPECT_NE(msg.find("legs[1].typo"), std::string::npos) << msg;
}

}  // namespace
}  // namespace stride
