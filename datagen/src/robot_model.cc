#include "stride/datagen/robot_model.h"

#include <console_bridge/console.h>
#include <urdf_parser/urdf_parser.h>

#include <Eigen/Eigenvalues>
#include <cmath>
#include <fstream>
#include <limits>
#include <set>
#include <sstream>

#include "stride/core/error.h"

namespace stride::datagen {
namespace {

Eigen::Isometry3d ToIsometry(const urdf::Pose& p) {
  Eigen::Isometry3d t = Eigen::Isometry3d::Identity();
  t.linear() = Eigen::Quaterniond(p.rotation.w, p.rotation.x, p.rotation.y, p.rotation.z)
                   .normalized()
                   .toRotationMatrix();
  t.translation() = Eigen::Vector3d(p.position.x, p.position.y, p.position.z);
  return t;
}

bool Moves(const urdf::Joint& j) { return j.type != urdf::Joint::FIXED; }

// Adds link `link` (at `pose` in the body frame) and, recursively, every link
// hung from it by fixed joints into `body`. Moving child joints are not
// followed; they start the next body. Sums mass and first moments; the
// second moments are collected about the body origin and moved to the
// centre of mass at the end (Finish).
struct Lumper {
  const std::string& file;
  ModelBody* body;
  Eigen::Matrix3d inertia_at_origin{Eigen::Matrix3d::Zero()};
  Eigen::Vector3d moment{Eigen::Vector3d::Zero()};

  void Add(const urdf::Link& link, const Eigen::Isometry3d& pose) {
    if (link.inertial) {
      const urdf::Inertial& in = *link.inertial;
      const Eigen::Isometry3d at = pose * ToIsometry(in.origin);
      Eigen::Matrix3d i;
      i << in.ixx, in.ixy, in.ixz, in.ixy, in.iyy, in.iyz, in.ixz, in.iyz, in.izz;
      const Eigen::Matrix3d r = at.linear();
      const Eigen::Vector3d c = at.translation();
      // Rotate into the body frame, then the parallel-axis term to its origin.
      inertia_at_origin += r * i * r.transpose() +
                           in.mass * (c.squaredNorm() * Eigen::Matrix3d::Identity() - c * c.transpose());
      body->mass += in.mass;
      moment += in.mass * c;
    }
    for (const urdf::CollisionSharedPtr& col : link.collision_array) {
      if (!col || !col->geometry) continue;
      CollisionShape s;
      s.pose = pose * ToIsometry(col->origin);
      switch (col->geometry->type) {
        case urdf::Geometry::BOX: {
          const auto& b = static_cast<const urdf::Box&>(*col->geometry);
          s.type = CollisionShape::Type::kBox;
          s.box_size = Eigen::Vector3d(b.dim.x, b.dim.y, b.dim.z);
          break;
        }
        case urdf::Geometry::CYLINDER: {
          const auto& c = static_cast<const urdf::Cylinder&>(*col->geometry);
          s.type = CollisionShape::Type::kCylinder;
          s.radius = c.radius;
          s.length = c.length;
          break;
        }
        case urdf::Geometry::SPHERE: {
          const auto& c = static_cast<const urdf::Sphere&>(*col->geometry);
          s.type = CollisionShape::Type::kSphere;
          s.radius = c.radius;
          break;
        }
        default:
          STRIDE_THROW_INPUT(file << ": link '" << link.name
                                  << "': mesh collision geometry is not supported; use boxes, "
                                     "cylinders and spheres");
      }
      const double smallest = s.type == CollisionShape::Type::kBox ? s.box_size.minCoeff()
                              : s.type == CollisionShape::Type::kCylinder
                                  ? std::min(s.radius, s.length)
                                  : s.radius;
      if (!(smallest > 0.0))
        STRIDE_THROW_INPUT(file << ": link '" << link.name
                                << "': a collision shape has a size that is not positive");
      body->shapes.push_back(s);
    }
    for (const urdf::LinkSharedPtr& child : link.child_links) {
      const urdf::Joint& j = *child->parent_joint;
      if (Moves(j)) continue;
      Add(*child, pose * ToIsometry(j.parent_to_joint_origin_transform));
    }
  }

  void Finish() {
    if (!(body->mass > 0.0))
      STRIDE_THROW_INPUT(file << ": link '" << body->name
                              << "' and the links fixed to it have no mass (an <inertial> is needed)");
    body->com = moment / body->mass;
    const Eigen::Vector3d c = body->com;
    body->inertia = inertia_at_origin - body->mass * (c.squaredNorm() * Eigen::Matrix3d::Identity() -
                                                      c * c.transpose());
  }
};

// Finds link `name` among the fixed descendants of `root` (root included);
// sets its pose relative to root.
bool FindFixedDescendant(const urdf::Link& root, const std::string& name, Eigen::Isometry3d pose,
                         Eigen::Isometry3d* out) {
  if (root.name == name) {
    *out = pose;
    return true;
  }
  for (const urdf::LinkSharedPtr& child : root.child_links) {
    const urdf::Joint& j = *child->parent_joint;
    if (Moves(j)) continue;
    if (FindFixedDescendant(*child, name, pose * ToIsometry(j.parent_to_joint_origin_transform),
                            out))
      return true;
  }
  return false;
}

std::string ReadFile(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) STRIDE_THROW_INPUT(path << ": cannot read the URDF file");
  std::stringstream s;
  s << in.rdbuf();
  return s.str();
}

}  // namespace

double RobotModel::TotalMass() const {
  double m = base.mass;
  for (const ModelLeg& leg : legs)
    for (const ModelBody& b : leg.bodies) m += b.mass;
  return m;
}

RobotModel LoadRobotModel(const RobotDescription& robot) {
  const std::string& file = robot.urdf;
  // urdfdom logs warnings (e.g. undefined visual materials) and errors to
  // stderr; what matters for stride is reported as InputError below.
  console_bridge::setLogLevel(console_bridge::CONSOLE_BRIDGE_LOG_NONE);
  const urdf::ModelInterfaceSharedPtr urdf = urdf::parseURDF(ReadFile(file));
  if (!urdf || !urdf->getRoot())
    STRIDE_THROW_INPUT(file << ": not a valid URDF (urdfdom could not parse it)");

  RobotModel model;
  model.name = urdf->getName();
  model.source = file;

  // Every joint that moves must be one of the 12 leg joints.
  std::set<std::string> leg_joints;
  for (std::size_t leg = 0; leg < robot.legs.size(); ++leg) {
    const LegDescription& d = robot.legs[leg];
    ModelLeg& m = model.legs[leg];
    m.name = d.name;
    const urdf::LinkConstSharedPtr foot = urdf->getLink(d.foot_link);
    if (!foot)
      STRIDE_THROW_INPUT(robot.source << ": legs[" << leg << "].foot_link: the URDF " << file
                                      << " has no link '" << d.foot_link << "'");
    // Walk up from the foot to the root, collecting the moving joints.
    std::vector<urdf::JointConstSharedPtr> chain;
    for (urdf::LinkConstSharedPtr l = foot; l->getParent(); l = l->getParent()) {
      const urdf::JointConstSharedPtr& j = l->parent_joint;
      if (!Moves(*j)) continue;
      if (j->type != urdf::Joint::REVOLUTE && j->type != urdf::Joint::CONTINUOUS)
        STRIDE_THROW_INPUT(file << ": joint '" << j->name << "' on the way to foot '" << d.foot_link
                                << "' is not revolute; a leg is three revolute joints");
      chain.insert(chain.begin(), j);
    }
    if (chain.size() != RobotDescription::kJointsPerLeg)
      STRIDE_THROW_INPUT(file << ": leg " << d.name << ": the chain from '" << urdf->getRoot()->name
                              << "' to foot '" << d.foot_link << "' has " << chain.size()
                              << " revolute joints; a quadruped leg needs exactly "
                              << RobotDescription::kJointsPerLeg
                              << " (hip abduction, hip flexion, knee)");
    for (int i = 0; i < RobotDescription::kJointsPerLeg; ++i) {
      const urdf::Joint& j = *chain[i];
      if (!leg_joints.insert(j.name).second)
        STRIDE_THROW_INPUT(file << ": joint '" << j.name << "' is in two legs; each leg needs its own "
                                << "three joints");
      ModelJoint& mj = m.joints[i];
      mj.name = j.name;
      // Parent body frame to this joint: the fixed joints between the parent
      // body's own joint (or the root) and this one, then this joint's origin.
      Eigen::Isometry3d origin = ToIsometry(j.parent_to_joint_origin_transform);
      const std::string& body_link =
          i == 0 ? urdf->getRoot()->name : chain[i - 1]->child_link_name;
      // The chain holds every moving joint from the root, so only fixed ones lie between.
      for (urdf::LinkConstSharedPtr l = urdf->getLink(j.parent_link_name); l->name != body_link;
           l = l->getParent())
        origin = ToIsometry(l->parent_joint->parent_to_joint_origin_transform) * origin;
      mj.origin = origin;
      mj.axis = Eigen::Vector3d(j.axis.x, j.axis.y, j.axis.z);
      if (!(mj.axis.norm() > 1e-9))
        STRIDE_THROW_INPUT(file << ": joint '" << j.name << "' has a zero axis");
      mj.axis.normalize();
      if (!j.limits)
        STRIDE_THROW_INPUT(file << ": joint '" << j.name
                                << "' has no <limit>; effort and velocity limits are required");
      mj.effort = j.limits->effort;
      mj.velocity = j.limits->velocity;
      if (!(mj.effort > 0.0) || !(mj.velocity > 0.0))
        STRIDE_THROW_INPUT(file << ": joint '" << j.name << "': <limit> effort (" << mj.effort
                                << ") and velocity (" << mj.velocity << ") must be positive");
      if (j.type == urdf::Joint::CONTINUOUS) {
        mj.lower = -std::numeric_limits<double>::infinity();
        mj.upper = std::numeric_limits<double>::infinity();
      } else {
        mj.lower = j.limits->lower;
        mj.upper = j.limits->upper;
        if (!(mj.lower < mj.upper))
          STRIDE_THROW_INPUT(file << ": joint '" << j.name << "': lower limit " << mj.lower
                                  << " rad is not below upper " << mj.upper << " rad");
      }
      // The body this joint moves: its child link and everything fixed to it.
      ModelBody& body = m.bodies[i];
      body.name = j.child_link_name;
      Lumper lump{file, &body};
      lump.Add(*urdf->getLink(j.child_link_name), Eigen::Isometry3d::Identity());
      lump.Finish();
      body.inertia += robot.drive.rotor_inertia * mj.axis * mj.axis.transpose();
    }
    // The foot: a fixed descendant of the last body with exactly one sphere.
    Eigen::Isometry3d foot_pose;
    if (!FindFixedDescendant(*urdf->getLink(chain[2]->child_link_name), d.foot_link,
                             Eigen::Isometry3d::Identity(), &foot_pose))
      STRIDE_THROW_INPUT(file << ": foot '" << d.foot_link << "' moves relative to the knee's link '"
                              << chain[2]->child_link_name << "'; it must hang on fixed joints");
    int spheres = 0;
    for (const urdf::CollisionSharedPtr& col : foot->collision_array)
      if (col && col->geometry && col->geometry->type == urdf::Geometry::SPHERE) {
        ++spheres;
        const Eigen::Vector3d centre = foot_pose * ToIsometry(col->origin).translation();
        const double radius = static_cast<const urdf::Sphere&>(*col->geometry).radius;
        m.foot = centre;
        m.foot_radius = radius;
      }
    if (spheres != 1)
      STRIDE_THROW_INPUT(file << ": foot link '" << d.foot_link << "' has " << spheres
                              << " sphere colliders; the foot must be exactly one sphere");
    const auto& shapes = m.bodies[2].shapes;
    m.foot_shape = -1;
    for (std::size_t s = 0; s < shapes.size(); ++s)
      if (shapes[s].type == CollisionShape::Type::kSphere &&
          (shapes[s].pose.translation() - m.foot).norm() < 1e-9 &&
          std::abs(shapes[s].radius - m.foot_radius) < 1e-12)
        m.foot_shape = static_cast<int>(s);
    STRIDE_CHECK(m.foot_shape >= 0);
  }

  // The base: the root and everything fixed to it.
  const urdf::Link& root = *urdf->getRoot();
  model.base.name = root.name;
  Lumper lump{file, &model.base};
  lump.Add(root, Eigen::Isometry3d::Identity());
  lump.Finish();

  // No other joint may move: it would be simulated as rigid without saying so.
  std::vector<urdf::LinkSharedPtr> links;
  urdf->getLinks(links);
  for (const urdf::LinkSharedPtr& l : links) {
    const urdf::JointSharedPtr& j = l->parent_joint;
    if (j && Moves(*j) && !leg_joints.count(j->name))
      STRIDE_THROW_INPUT(file << ": joint '" << j->name << "' moves but is not part of the four "
                              << "legs named in " << robot.source
                              << "; a 4 x 3-joint quadruped has no other moving joints");
  }
  return model;
}

}  // namespace stride::datagen
