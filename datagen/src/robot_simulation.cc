#include "stride/datagen/robot_simulation.h"

#include <BulletCollision/CollisionDispatch/btInternalEdgeUtility.h>
#include <BulletCollision/CollisionShapes/btHeightfieldTerrainShape.h>
#include <BulletCollision/CollisionShapes/btTriangleInfoMap.h>
#include <BulletDynamics/Featherstone/btMultiBody.h>
#include <BulletDynamics/Featherstone/btMultiBodyConstraintSolver.h>
#include <BulletDynamics/Featherstone/btMultiBodyDynamicsWorld.h>
#include <BulletDynamics/Featherstone/btMultiBodyLinkCollider.h>
#include <btBulletDynamicsCommon.h>

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <cmath>
#include <limits>
#include <mutex>
#include <vector>

#include "height_field_shape.h"
#include "stride/core/error.h"

namespace stride::datagen {
namespace {

constexpr int kTerrainGroup = 1;
constexpr int kRobotGroup = 2;
// Overhangs (the map's `ceiling` layer): apart from the ground, so rays down
// (CastRayDown) see the ground only.
constexpr int kCeilingGroup = 4;
// m. Thickness of a ceiling column: its top is not modelled, it only has to
// be solid where the robot can reach it from below or from the side.
constexpr double kCeilingThickness = 1.0;
constexpr int kLegs = RobotDescription::kLegs;
constexpr int kJoints = RobotDescription::kJoints;
// Collider user indices: 0..3 legs, kBaseIndex base, kTerrainIndex terrain.
constexpr int kBaseIndex = 10;
constexpr int kTerrainIndex = 11;
// rad/s beyond a joint's velocity limit at which its drive brakes with full effort.
constexpr double kOverspeed = 0.5;
// A manifold point closer than this counts as touching, m.
constexpr double kContactDistance = 0.003;

// Smooths contact normals at height-field triangle edges so that a foot
// sliding over a flat field does not bump on internal edges (what pybullet
// does with btAdjustInternalEdgeContacts).
bool AdjustInternalEdgeContact(btManifoldPoint& cp, const btCollisionObjectWrapper* w0, int part0,
                               int index0, const btCollisionObjectWrapper* w1, int part1,
                               int index1) {
  if (w0->getCollisionShape()->getShapeType() == TERRAIN_SHAPE_PROXYTYPE) {
    btAdjustInternalEdgeContacts(cp, w0, w1, part0, index0);
  } else if (w1->getCollisionShape()->getShapeType() == TERRAIN_SHAPE_PROXYTYPE) {
    btAdjustInternalEdgeContacts(cp, w1, w0, part1, index1);
  }
  return true;
}

// The callback is process-wide: set it once, thread-safely.
void InstallContactCallback() {
  static std::once_flag once;
  std::call_once(once, [] { gContactAddedCallback = AdjustInternalEdgeContact; });
}

btVector3 ToBt(const Eigen::Vector3d& v) {
  return btVector3(btScalar(v.x()), btScalar(v.y()), btScalar(v.z()));
}
Eigen::Vector3d ToEigen(const btVector3& v) { return {v.x(), v.y(), v.z()}; }

btQuaternion ToBt(const Eigen::Quaterniond& q) {
  return btQuaternion(btScalar(q.x()), btScalar(q.y()), btScalar(q.z()), btScalar(q.w()));
}

// Bullet's link frame is the body's principal inertia frame at its centre of
// mass. Returns it (in the body frame) and the principal moments.
Eigen::Isometry3d PrincipalFrame(const ModelBody& b, Eigen::Vector3d* moments) {
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> eig(0.5 * (b.inertia + b.inertia.transpose()));
  Eigen::Matrix3d r = eig.eigenvectors();
  if (r.determinant() < 0) r.col(2) = -r.col(2);
  *moments = eig.eigenvalues().cwiseMax(1e-9);
  Eigen::Isometry3d t = Eigen::Isometry3d::Identity();
  t.linear() = r;
  t.translation() = b.com;
  return t;
}

btTransform ToBt(const Eigen::Isometry3d& t) {
  const Eigen::Quaterniond q(t.linear());
  return btTransform(ToBt(q), ToBt(Eigen::Vector3d(t.translation())));
}

}  // namespace

void RobotSimulation::Options::Validate() const {
  if (!(time_step > 0.0 && time_step <= 0.02))
    STRIDE_THROW_INPUT("simulation.time_step: expected a number in (0, 0.02] s, got " << time_step);
  if (solver_iterations < 1 || solver_iterations > 100)
    STRIDE_THROW_INPUT("simulation.solver_iterations: expected an integer in [1, 100], got "
                       << solver_iterations);
  if (!(margin > 0.0 && margin <= 0.05))
    STRIDE_THROW_INPUT("simulation.margin: expected a number in (0, 0.05] m, got " << margin);
}

struct RobotSimulation::Bullet {
  // Order matters for destruction: world last-declared-first-destroyed.
  btDefaultCollisionConfiguration config;
  btCollisionDispatcher dispatcher{&config};
  btDbvtBroadphase broadphase;
  btMultiBodyConstraintSolver solver;
  btMultiBodyDynamicsWorld world{&dispatcher, &broadphase, &solver, &config};

  std::vector<float> heights;  // the height field keeps a pointer to this
  std::unique_ptr<btHeightfieldTerrainShape> terrain_shape;
  std::unique_ptr<btTriangleInfoMap> edge_info;
  std::unique_ptr<btCollisionObject> terrain;
  // The ceiling: one box per run of cells of equal ceiling height along a row.
  std::vector<std::unique_ptr<btBoxShape>> ceiling_boxes;
  std::unique_ptr<btCompoundShape> ceiling_shape;
  std::unique_ptr<btCollisionObject> ceiling;

  // Shapes of every body: children of one compound per Bullet link.
  std::vector<std::unique_ptr<btCollisionShape>> shapes;
  std::vector<std::unique_ptr<btCompoundShape>> compounds;
  std::unique_ptr<btMultiBody> body;
  std::unique_ptr<btMultiBodyLinkCollider> base_collider;
  std::vector<std::unique_ptr<btMultiBodyLinkCollider>> link_colliders;
  // Each Bullet link's frame in its body's frame (principal axes at the centre of mass).
  Eigen::Isometry3d base_frame{Eigen::Isometry3d::Identity()};
  std::array<Eigen::Isometry3d, kJoints> link_frame{};
  std::array<Eigen::Vector3d, kLegs> foot_in_link{};  // foot centre in the knee link's Bullet frame
  std::array<double, kLegs> foot_radius{};
  double min_h{0}, max_h{0};  // the height field's z range, m

  ~Bullet() {
    for (auto& c : link_colliders)
      if (c) world.removeCollisionObject(c.get());
    if (base_collider) world.removeCollisionObject(base_collider.get());
    if (body) world.removeMultiBody(body.get());
    if (terrain) world.removeCollisionObject(terrain.get());
    if (ceiling) world.removeCollisionObject(ceiling.get());
  }

  // Boxes hanging from `c`'s cells upward (NaN: open), merged along rows.
  void AddCeiling(const terrain::HeightMap& map, const terrain::HeightMap::Layer& c) {
    const double res = map.resolution();
    ceiling_shape = std::make_unique<btCompoundShape>();
    for (int i = 0; i < map.rows(); ++i)
      for (int j = 0; j < map.cols();) {
        const float under = c(i, j);
        if (std::isnan(under)) {
          ++j;
          continue;
        }
        if (std::isinf(under))
          STRIDE_THROW_INPUT("height map: ceiling cell ("
                             << i << ", " << j << ") is " << under
                             << "; expected a height, or NaN where open");
        int end = j + 1;
        while (end < map.cols() && c(i, end) == under) ++end;
        ceiling_boxes.push_back(std::make_unique<btBoxShape>(
            btVector3(btScalar(0.5 * res), btScalar(0.5 * res * (end - j)),
                      btScalar(0.5 * kCeilingThickness))));
        ceiling_boxes.back()->setMargin(0);
        const Eigen::Vector2d first = map.CellCenter({i, j});
        btTransform t;
        t.setIdentity();
        t.setOrigin(btVector3(btScalar(first.x()), btScalar(first.y() + 0.5 * res * (end - j - 1)),
                              btScalar(under + 0.5 * kCeilingThickness)));
        ceiling_shape->addChildShape(t, ceiling_boxes.back().get());
        j = end;
      }
    if (ceiling_boxes.empty()) return;
    ceiling = std::make_unique<btCollisionObject>();
    ceiling->setCollisionShape(ceiling_shape.get());
    ceiling->setFriction(1);
    ceiling->setRestitution(0);
    ceiling->setUserIndex(kTerrainIndex);
    ceiling->setCollisionFlags(ceiling->getCollisionFlags() | btCollisionObject::CF_STATIC_OBJECT);
    world.addCollisionObject(ceiling.get(), kCeilingGroup, kRobotGroup);
  }
};

RobotSimulation::RobotSimulation(const terrain::HeightMap& map, const RobotDescription& robot,
                                 const RobotModel& model, const Options& options)
    : options_(options), bullet_(std::make_unique<Bullet>()) {
  options_.Validate();
  InstallContactCallback();
  Bullet& b = *bullet_;
  b.world.setGravity(btVector3(0, 0, btScalar(-9.81)));
  b.world.getSolverInfo().m_numIterations = options_.solver_iterations;

  // --- Terrain: Bullet indexes data[y * width + x]; x = map rows, y = cols.
  const int rows = map.rows(), cols = map.cols();
  const auto [lo, hi] = map.ElevationRange();
  if (!std::isfinite(lo)) STRIDE_THROW_INPUT("height map: no known (non-NaN) cell to simulate on");
  b.heights.resize(static_cast<std::size_t>(rows) * cols);
  for (int i = 0; i < rows; ++i)
    for (int j = 0; j < cols; ++j) {
      const float h = map.elevation()(i, j);
      b.heights[static_cast<std::size_t>(j) * rows + i] = std::isnan(h) ? lo : h;
    }
  // A range just wider than the data: the box stays non-degenerate on flat maps,
  // and robot shapes above the highest cell do not reach the narrow phase.
  const double min_h = lo - 0.05, max_h = hi + 0.05;
  b.min_h = min_h;
  b.max_h = max_h;
  if (options_.bullet_height_field)
    b.terrain_shape = std::make_unique<btHeightfieldTerrainShape>(
        rows, cols, b.heights.data(), btScalar(min_h), btScalar(max_h), 2, false);
  else
    b.terrain_shape = std::make_unique<HeightFieldShape>(rows, cols, b.heights.data(),
                                                         btScalar(min_h), btScalar(max_h));
  b.terrain_shape->setLocalScaling(
      btVector3(btScalar(map.resolution()), btScalar(map.resolution()), 1));
  b.edge_info = std::make_unique<btTriangleInfoMap>();
  btGenerateInternalEdgeInfo(b.terrain_shape.get(), b.edge_info.get());
  b.terrain = std::make_unique<btCollisionObject>();
  b.terrain->setCollisionShape(b.terrain_shape.get());
  // Bullet centres the field on its bounding box.
  btTransform t;
  t.setIdentity();
  t.setOrigin(btVector3(btScalar(map.origin().x() + 0.5 * (rows - 1) * map.resolution()),
                        btScalar(map.origin().y() + 0.5 * (cols - 1) * map.resolution()),
                        btScalar(0.5 * (min_h + max_h))));
  b.terrain->setWorldTransform(t);
  b.terrain->setFriction(1);
  b.terrain->setRestitution(0);
  b.terrain->setUserIndex(kTerrainIndex);
  b.terrain->setCollisionFlags(b.terrain->getCollisionFlags() |
                               btCollisionObject::CF_STATIC_OBJECT |
                               btCollisionObject::CF_CUSTOM_MATERIAL_CALLBACK);
  b.world.addCollisionObject(b.terrain.get(), kTerrainGroup, kRobotGroup);
  if (map.HasLayer("ceiling")) b.AddCeiling(map, map.layer("ceiling"));

  // --- Robot: one Bullet link per moving body, frames at the principal axes.
  Eigen::Vector3d base_moments;
  b.base_frame = PrincipalFrame(model.base, &base_moments);
  b.body = std::make_unique<btMultiBody>(kJoints, btScalar(model.base.mass), ToBt(base_moments),
                                         false, false);
  btMultiBody& body = *b.body;
  std::array<Eigen::Vector3d, kJoints> moments;
  for (int leg = 0; leg < kLegs; ++leg) {
    const ModelLeg& l = model.legs[leg];
    for (int j = 0; j < 3; ++j) {
      const int i = 3 * leg + j;
      b.link_frame[i] = PrincipalFrame(l.bodies[j], &moments[i]);
      const Eigen::Isometry3d& parent = j == 0 ? b.base_frame : b.link_frame[i - 1];
      const Eigen::Isometry3d& child = b.link_frame[i];
      const ModelJoint& joint = l.joints[j];
      // Orientation of the child's frame in the parent's at q = 0; Bullet
      // wants the rotation taking parent coordinates to child coordinates.
      const Eigen::Matrix3d z = parent.linear().transpose() * joint.origin.linear() * child.linear();
      const Eigen::Quaterniond parent_to_child(z.transpose());
      const Eigen::Vector3d axis = child.linear().transpose() * joint.axis;
      const Eigen::Vector3d pivot_in_parent =
          parent.linear().transpose() * (joint.origin.translation() - parent.translation());
      const Eigen::Vector3d com_from_pivot = child.linear().transpose() * child.translation();
      body.setupRevolute(i, btScalar(l.bodies[j].mass), ToBt(moments[i]), j == 0 ? -1 : i - 1,
                         ToBt(parent_to_child), ToBt(axis), ToBt(pivot_in_parent),
                         ToBt(com_from_pivot), true);
    }
    b.foot_in_link[leg] = b.link_frame[3 * leg + 2].inverse() * l.foot;
    b.foot_radius[leg] = l.foot_radius;
  }
  body.finalizeMultiDof();
  body.setCanSleep(false);
  body.setLinearDamping(0);
  body.setAngularDamping(0);
  body.setHasSelfCollision(false);
  b.world.addMultiBody(&body);

  // Colliders: every URDF shape of a body, in its Bullet link frame.
  const auto make_compound = [&](const ModelBody& mb, const Eigen::Isometry3d& frame) {
    auto compound = std::make_unique<btCompoundShape>(false, static_cast<int>(mb.shapes.size()));
    for (const CollisionShape& cs : mb.shapes) {
      std::unique_ptr<btCollisionShape> shape;
      switch (cs.type) {
        case CollisionShape::Type::kBox:
          shape = std::make_unique<btBoxShape>(ToBt(Eigen::Vector3d(0.5 * cs.box_size)));
          break;
        case CollisionShape::Type::kCylinder:
          shape = std::make_unique<btCylinderShapeZ>(
              btVector3(btScalar(cs.radius), btScalar(cs.radius), btScalar(0.5 * cs.length)));
          break;
        case CollisionShape::Type::kSphere:
          shape = std::make_unique<btSphereShape>(btScalar(cs.radius));
          break;
      }
      // A sphere is a point with its radius as margin; other shapes get a thin one.
      if (cs.type != CollisionShape::Type::kSphere) shape->setMargin(btScalar(options_.margin));
      compound->addChildShape(ToBt(frame.inverse() * cs.pose), shape.get());
      b.shapes.push_back(std::move(shape));
    }
    btCompoundShape* raw = compound.get();
    b.compounds.push_back(std::move(compound));
    return raw;
  };
  const auto add_collider = [&](btCompoundShape* shape, int link, int user_index) {
    auto c = std::make_unique<btMultiBodyLinkCollider>(&body, link);
    c->setCollisionShape(shape);
    c->setUserIndex(user_index);
    c->setFriction(btScalar(robot.foot_friction));
    c->setRestitution(0);
    b.world.addCollisionObject(c.get(), kRobotGroup, kTerrainGroup | kCeilingGroup);
    return c;
  };
  if (!model.base.shapes.empty()) {
    b.base_collider = add_collider(make_compound(model.base, b.base_frame), -1, kBaseIndex);
    body.setBaseCollider(b.base_collider.get());
  }
  for (int leg = 0; leg < kLegs; ++leg)
    for (int j = 0; j < 3; ++j) {
      const int i = 3 * leg + j;
      const ModelBody& mb = model.legs[leg].bodies[j];
      if (mb.shapes.empty()) continue;
      b.link_colliders.push_back(add_collider(make_compound(mb, b.link_frame[i]), i, leg));
      body.getLink(i).m_collider = b.link_colliders.back().get();
    }
  for (int leg = 0; leg < kLegs; ++leg)
    for (int j = 0; j < 3; ++j) {
      const ModelJoint& joint = model.legs[leg].joints[j];
      effort_[3 * leg + j] = joint.effort;
      velocity_limit_[3 * leg + j] = joint.velocity;
    }
  no_load_speed_ = robot.drive.no_load_speed;
  Reset(Eigen::Vector3d(map.origin().x(), map.origin().y(), hi + 1.0), 0.0, JointVector::Zero());
}

RobotSimulation::~RobotSimulation() = default;

void RobotSimulation::Reset(const Eigen::Vector3d& position, double yaw, const JointVector& q) {
  Reset(position, Eigen::Quaterniond(Eigen::AngleAxisd(yaw, Eigen::Vector3d::UnitZ())), q);
}

void RobotSimulation::Reset(const Eigen::Vector3d& position, const Eigen::Quaterniond& orientation,
                            const JointVector& q) {
  Bullet& b = *bullet_;
  btMultiBody& body = *b.body;
  Eigen::Isometry3d base = Eigen::Isometry3d::Identity();
  base.linear() = orientation.normalized().toRotationMatrix();
  base.translation() = position;
  const Eigen::Isometry3d link = base * b.base_frame;
  body.setBasePos(ToBt(Eigen::Vector3d(link.translation())));
  // Bullet stores the world-to-base rotation.
  body.setWorldToBaseRot(ToBt(Eigen::Quaterniond(link.linear())).inverse());
  body.setBaseVel(btVector3(0, 0, 0));
  body.setBaseOmega(btVector3(0, 0, 0));
  for (int i = 0; i < kJoints; ++i) {
    body.setJointPos(i, btScalar(q[i]));
    body.setJointVel(i, 0);
  }
  body.clearForcesAndTorques();
  body.clearConstraintForces();
  btAlignedObjectArray<btQuaternion> world_to_local;
  btAlignedObjectArray<btVector3> local_origin;
  body.forwardKinematics(world_to_local, local_origin);
  body.updateCollisionObjectWorldTransforms(world_to_local, local_origin);
  // Forget cached contacts (and the solver's warm start with them).
  auto clean = [&](btCollisionObject* c) {
    if (c->getBroadphaseHandle())
      b.broadphase.getOverlappingPairCache()->cleanProxyFromPairs(c->getBroadphaseHandle(),
                                                                  &b.dispatcher);
    b.world.updateSingleAabb(c);
  };
  if (b.base_collider) clean(b.base_collider.get());
  for (auto& c : b.link_colliders) clean(c.get());
  state_.torque.setZero();
  ReadState();
}

void RobotSimulation::SetFootFriction(double friction) {
  if (!(friction >= 0.0 && friction <= 10.0))
    STRIDE_THROW_INPUT("foot friction: expected a number in [0, 10], got " << friction);
  for (auto& c : bullet_->link_colliders) c->setFriction(btScalar(friction));
}

void RobotSimulation::Step(const JointVector& torque, const Eigen::Vector3d& base_force) noexcept {
  btMultiBody& body = *bullet_->body;
  for (int i = 0; i < kJoints; ++i) {
    // The drive: full effort to brake; in the direction of motion the
    // torque-speed envelope. Past the velocity limit its speed loop brakes,
    // with full effort at kOverspeed rad/s over the limit.
    const double qd = state_.qd[i];
    double t = std::isfinite(torque[i]) ? torque[i] : 0.0;
    const double over = std::abs(qd) - velocity_limit_[i];
    if (over > 0.0) {
      const double brake = -std::copysign(effort_[i] * std::min(1.0, over / kOverspeed), qd);
      t = t * qd < 0.0 ? std::clamp(t + brake, -effort_[i], effort_[i]) : brake;
    } else {
      const double ahead = effort_[i] * std::max(0.0, 1.0 - std::abs(qd) / no_load_speed_);
      t = t * qd > 0.0 ? std::clamp(t, -ahead, ahead) : std::clamp(t, -effort_[i], effort_[i]);
    }
    state_.torque[i] = t;
    body.addJointTorque(i, btScalar(t));
  }
  body.addBaseForce(ToBt(base_force));
  const btScalar dt = btScalar(options_.time_step);
  bullet_->world.stepSimulation(dt, 1, dt);
  // The velocity limit is hard: what an impact or the coupling of the legs
  // adds beyond it within a step, the drive's speed loop takes out.
  for (int i = 0; i < kJoints; ++i) {
    const double qd = body.getJointVel(i);
    if (std::abs(qd) > velocity_limit_[i])
      body.setJointVel(i, btScalar(std::copysign(velocity_limit_[i], qd)));
  }
  ++steps_;
  ReadState();
}

void RobotSimulation::ReadState() noexcept {
  Bullet& b = *bullet_;
  const btMultiBody& body = *b.body;
  const btQuaternion r = body.getWorldToBaseRot().inverse();
  Eigen::Isometry3d link = Eigen::Isometry3d::Identity();
  link.linear() = Eigen::Quaterniond(r.w(), r.x(), r.y(), r.z()).toRotationMatrix();
  link.translation() = ToEigen(body.getBasePos());
  const Eigen::Isometry3d base = link * b.base_frame.inverse();
  state_.position = base.translation();
  state_.orientation = Eigen::Quaterniond(base.linear());
  state_.angular_velocity = ToEigen(body.getBaseOmega());
  // Bullet's base velocity is the centre of mass's; the base frame's origin
  // moves with the rotation about it too.
  state_.linear_velocity = ToEigen(body.getBaseVel()) +
                           state_.angular_velocity.cross(base.translation() - link.translation());
  for (int i = 0; i < kJoints; ++i) {
    state_.q[i] = body.getJointPos(i);
    state_.qd[i] = body.getJointVel(i);
  }
  state_.foot_contact.fill(false);
  state_.leg_contact.fill(false);
  state_.base_contact = false;
  btDispatcher& d = b.dispatcher;
  for (int m = 0; m < d.getNumManifolds(); ++m) {
    const btPersistentManifold* pm = d.getManifoldByIndexInternal(m);
    for (int side = 0; side < 2; ++side) {
      const btCollisionObject* o = side == 0 ? pm->getBody0() : pm->getBody1();
      const int index = o->getUserIndex();
      for (int p = 0; p < pm->getNumContacts(); ++p) {
        const btManifoldPoint& cp = pm->getContactPoint(p);
        if (cp.getDistance() >= btScalar(kContactDistance)) continue;
        if (index == kBaseIndex) state_.base_contact = true;
        if (index < 0 || index >= kLegs) continue;
        // Foot or another part of the leg: by the distance from the foot centre.
        const btVector3 at = side == 0 ? cp.getPositionWorldOnA() : cp.getPositionWorldOnB();
        const btVector3 centre = body.getLink(3 * index + 2).m_collider->getWorldTransform() *
                                 ToBt(b.foot_in_link[index]);
        if ((at - centre).length() <= btScalar(b.foot_radius[index] + 0.005)) {
          state_.foot_contact[index] = true;
        } else {
          state_.leg_contact[index] = true;
        }
      }
    }
  }
}

std::array<Eigen::Vector3d, RobotDescription::kLegs> RobotSimulation::FootColliderPositions()
    const {
  const Bullet& b = *bullet_;
  std::array<Eigen::Vector3d, kLegs> out;
  for (int leg = 0; leg < kLegs; ++leg) {
    // The knee link's Bullet frame in the world, from the multibody itself
    // (a link without shapes has no collider to ask).
    const int i = 3 * leg + 2;
    const btVector3 p = b.body->localPosToWorld(i, ToBt(b.foot_in_link[leg]));
    out[leg] = ToEigen(p);
  }
  return out;
}

std::optional<double> RobotSimulation::CastRayDown(const Eigen::Vector2d& xy) const {
  // A short ray: Bullet reports the hit as a fraction of it, in float.
  const btVector3 from(btScalar(xy.x()), btScalar(xy.y()), btScalar(bullet_->max_h + 0.1));
  const btVector3 to(btScalar(xy.x()), btScalar(xy.y()), btScalar(bullet_->min_h - 0.1));
  btCollisionWorld::ClosestRayResultCallback hit(from, to);
  hit.m_collisionFilterGroup = kRobotGroup;
  hit.m_collisionFilterMask = kTerrainGroup;
  bullet_->world.rayTest(from, to, hit);
  if (!hit.hasHit()) return std::nullopt;
  return hit.m_hitPointWorld.z();
}

}  // namespace stride::datagen
