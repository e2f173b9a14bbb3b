#include "stride/datagen/robot_model.h"

#include <gtest/gtest.h>
#include <unistd.h>

#include <Eigen/Eigenvalues>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <regex>
#include <sstream>
#include <string>

#include "stride/core/config.h"
#include "stride/core/error.h"
#include "stride/datagen/acceptance.h"
#include "stride/datagen/rollout.h"
#include "test_robot.h"
#include "test_util.h"

namespace stride::datagen {
namespace {

using testing::DefaultModel;
using testing::DefaultRobot;

std::string Read(const std::string& path) {
  std::ifstream in(path);
  std::stringstream s;
  s << in.rdbuf();
  return s.str();
}

using stride::testing::ErrorOf;

// A folder with a robot YAML (the default one's text, edited) and a URDF.
class RobotFiles {
 public:
  RobotFiles() {
    dir_ = std::filesystem::temp_directory_path() /
           ("stride_robot_model_test_" + std::to_string(::getpid()) + "_" + std::to_string(n_++));
    std::filesystem::create_directories(dir_);
  }
  ~RobotFiles() { std::filesystem::remove_all(dir_); }
  RobotDescription Write(const std::string& urdf,
                         std::string yaml = Read(testing::DefaultRobotPath())) {
    std::ofstream(dir_ / "robot.urdf") << urdf;
    yaml = std::regex_replace(yaml, std::regex("urdf: [^ ]+"), "urdf: robot.urdf");
    std::ofstream((dir_ / "robot.yaml").string()) << yaml;
    return LoadRobot((dir_ / "robot.yaml").string());
  }

 private:
  static inline int n_ = 0;
  std::filesystem::path dir_;
};

std::string AnymalUrdf() {
  return Read(std::string(STRIDE_SOURCE_DIR) + "/configs/robots/anymal_c/urdf/anymal.urdf");
}

// The text with `from` replaced by `to` (which must occur).
std::string Replace(std::string text, const std::string& from, const std::string& to) {
  const auto at = text.find(from);
  EXPECT_NE(at, std::string::npos) << from;
  if (at != std::string::npos) text.replace(at, from.size(), to);
  return text;
}

TEST(RobotModel, AnymalCFromItsUrdf) {
  const RobotModel& m = DefaultModel();
  // The sum of every <inertial> mass in the file (52.13 kg).
  EXPECT_NEAR(m.TotalMass(), 52.13485, 1e-6);
  EXPECT_EQ(m.base.name, "base");
  EXPECT_GE(m.base.shapes.size(), 5u);  // trunk box, its four cylinders, the faces
  const char* names[] = {"HAA", "HFE", "KFE"};
  for (int leg = 0; leg < RobotDescription::kLegs; ++leg) {
    const ModelLeg& l = m.legs[leg];
    for (int j = 0; j < 3; ++j) {
      EXPECT_EQ(l.joints[j].name, DefaultRobot().legs[leg].name + "_" + names[j]);
      EXPECT_EQ(l.joints[j].effort, 80.0);
      EXPECT_EQ(l.joints[j].velocity, 7.5);
      EXPECT_NEAR(l.joints[j].axis.norm(), 1.0, 1e-12);
      EXPECT_GT(l.bodies[j].mass, 0.0);
      // Lumped inertia is symmetric and positive definite, rotor included.
      EXPECT_LT((l.bodies[j].inertia - l.bodies[j].inertia.transpose()).norm(), 1e-12);
      EXPECT_GT(l.bodies[j].inertia.eigenvalues().real().minCoeff(), 0.0);
      EXPECT_FALSE(l.bodies[j].shapes.empty()) << l.bodies[j].name;
    }
    EXPECT_NEAR(l.foot_radius, 0.03, 1e-12);
    EXPECT_EQ(l.bodies[2].shapes[l.foot_shape].type, CollisionShape::Type::kSphere);
  }
  EXPECT_NEAR(m.legs[0].joints[0].lower, -0.72, 1e-12);
  EXPECT_NEAR(m.legs[0].joints[0].upper, 0.49, 1e-12);
  // The reflected rotor inertia is added about the joint axis.
  RobotDescription no_rotor = DefaultRobot();
  no_rotor.drive.rotor_inertia = 0.0;
  const RobotModel bare = LoadRobotModel(no_rotor);
  const ModelJoint& knee = m.legs[0].joints[2];
  const double about = knee.axis.dot(m.legs[0].bodies[2].inertia * knee.axis) -
                       knee.axis.dot(bare.legs[0].bodies[2].inertia * knee.axis);
  EXPECT_NEAR(about, DefaultRobot().drive.rotor_inertia, 1e-12);
}

TEST(RobotModel, NotAQuadrupedIsAClearError) {
  RobotFiles files;
  // A knee welded: that leg has two joints.
  const std::string welded = Replace(AnymalUrdf(), "<joint name=\"LH_KFE\" type=\"revolute\">",
                                     "<joint name=\"LH_KFE\" type=\"fixed\">");
  std::string msg = ErrorOf([&] { LoadRobotModel(files.Write(welded)); });
  EXPECT_NE(msg.find("robot.urdf"), std::string::npos) << msg;
  EXPECT_NE(msg.find("leg LH"), std::string::npos) << msg;
  EXPECT_NE(msg.find("2 revolute joints"), std::string::npos) << msg;
  // A foot link the URDF does not have.
  msg = ErrorOf([&] {
    LoadRobotModel(files.Write(AnymalUrdf(), Replace(Read(testing::DefaultRobotPath()),
                                                     "foot_link: RF_FOOT", "foot_link: RF_PAW")));
  });
  EXPECT_NE(msg.find("legs[1].foot_link"), std::string::npos) << msg;
  EXPECT_NE(msg.find("RF_PAW"), std::string::npos) << msg;
  // A prismatic joint in a leg.
  msg = ErrorOf([&] {
    LoadRobotModel(files.Write(Replace(AnymalUrdf(), "<joint name=\"RF_HFE\" type=\"revolute\">",
                                       "<joint name=\"RF_HFE\" type=\"prismatic\">")));
  });
  EXPECT_NE(msg.find("RF_HFE"), std::string::npos) << msg;
  EXPECT_NE(msg.find("not revolute"), std::string::npos) << msg;
  // A foot without its sphere.
  msg = ErrorOf([&] {
    LoadRobotModel(files.Write(
        Replace(AnymalUrdf(), "<sphere radius=\"0.03\"/>", "<box size=\"0.03 0.03 0.03\"/>")));
  });
  EXPECT_NE(msg.find("LF_FOOT"), std::string::npos) << msg;
  EXPECT_NE(msg.find("sphere"), std::string::npos) << msg;
  // Not XML at all.
  msg = ErrorOf([&] { LoadRobotModel(files.Write("<robot name='x'><link name='a'>")); });
  EXPECT_NE(msg.find("not a valid URDF"), std::string::npos) << msg;
}

// ANYmal C scaled by `s`: lengths x s, masses x s^3, inertias x s^5.
std::string ScaledUrdf(double s) {
  std::string text = AnymalUrdf();
  const auto scale_attr = [&](const std::string& attr, double factor) {
    const std::regex re(attr + "=\"([^\"]*)\"");
    std::string out;
    auto begin = std::sregex_iterator(text.begin(), text.end(), re);
    std::size_t last = 0;
    for (auto it = begin; it != std::sregex_iterator(); ++it) {
      out += text.substr(last, it->position() - last);
      std::istringstream values((*it)[1].str());
      std::ostringstream scaled;
      scaled.precision(12);
      double v;
      bool first = true;
      while (values >> v) {
        scaled << (first ? "" : " ") << v * factor;
        first = false;
      }
      out += attr + "=\"" + scaled.str() + "\"";
      last = it->position() + it->length();
    }
    text = out + text.substr(last);
  };
  scale_attr("xyz", s);
  scale_attr("size", s);
  scale_attr("length", s);
  scale_attr("radius", s);
  scale_attr("value", s * s * s);
  for (const char* i : {"ixx", "ixy", "ixz", "iyy", "iyz", "izz"}) scale_attr(i, std::pow(s, 5));
  return Replace(text, "<robot name=\"anymal\">", "<robot name=\"small_anymal\">");
}

TEST(RobotModel, AnotherQuadrupedLoadsAndStands) {
  const double s = 0.6;
  std::string yaml = Read(testing::DefaultRobotPath());
  yaml = Replace(yaml, "standing_height: 0.52", "standing_height: " + std::to_string(0.52 * s));
  // Torques of a robot scaled by s grow as s^4 (weight x lever), its time
  // as s^0.5 (Froude): stiffness as s^4, damping as s^4.5. Same drives.
  yaml = Replace(yaml, "stance_kp: 300.0", "stance_kp: " + std::to_string(300.0 * std::pow(s, 4)));
  yaml = Replace(yaml, "stance_kd: 20.0", "stance_kd: " + std::to_string(20.0 * std::pow(s, 4.5)));
  yaml = Replace(yaml, "swing_kp: 300.0", "swing_kp: " + std::to_string(300.0 * std::pow(s, 4)));
  yaml = Replace(yaml, "swing_kd: 8.0", "swing_kd: " + std::to_string(8.0 * std::pow(s, 4.5)));
  RobotFiles files;
  const RobotDescription robot = files.Write(ScaledUrdf(s), yaml);
  const RobotModel model = LoadRobotModel(robot);
  EXPECT_NEAR(model.TotalMass(), 52.13485 * s * s * s, 1e-6);
  const terrain::HeightMap map = FlatTestMap();
  RolloutOptions o;
  o.pushes.enabled = false;
  RolloutRunner runner(map, robot, o);
  // Standing at the goal: the spawn settles and the arrival is settled.
  const RolloutResult r = runner.Run({0, 0, 0}, {0, 0, 0}, 2, RandomStream(3));
  EXPECT_FALSE(r.invalid_spawn);
  EXPECT_EQ(r.labels.n_success, 2);
  for (const TrialResult& t : r.trials) {
    EXPECT_LT(t.settle_slide, 0.01);
    EXPECT_EQ(t.end.feet_in_contact, 4);
  }
}

}  // namespace
}  // namespace stride::datagen
