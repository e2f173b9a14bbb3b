#include "stride/datagen/robot_simulation.h"

#include <BulletCollision/CollisionDispatch/btInternalEdgeUtility.h>
#include <BulletCollision/CollisionShapes/btHeightfieldTerrainShape.h>
#include <BulletCollision/CollisionShapes/btTriangleInfoMap.h>
#include <BulletDynamics/Featherstone/btMultiBody.h>
#include <BulletDynamics/Featherstone/btMultiBodyConstraintSolver.h>
#include <BulletDynamics/Featherstone/btMultiBodyDynamicsWorld.h>
#include <BulletDynamics/Featherstone/btMultiBodyLinkCollider.h>
#include <btBulletDynamicsCommon.h>

#include <cmath>
#include <limits>
#include <mutex>
#include <vector>

#include "stride/core/error.h"

namespace stride::datagen {
namespace {

constexpr int kTerrainGroup = 1;
constexpr int kRobotGroup = 2;
constexpr int kLegs = RobotDescription::kLegs;
constexpr int kJoints = RobotDescription::kJoints;
// Collider user indices: 0..3 feet, kBaseIndex base, kTerrainIndex terrain.
constexpr int kBaseIndex = 10;
constexpr int kTerrainIndex = 11;
// A manifold point closer than this counts as touching, m.
constexpr double kContactDistance = 0.003;
// Gap between the lower end of the shank capsule's axis and the foot centre, m.
constexpr double kShankGap = 0.06;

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

btVector3 CylinderInertia(double mass, double length, double radius, int axis) {
  const double along = 0.5 * mass * radius * radius;
  const double across = mass * (3 * radius * radius + length * length) / 12.0;
  const btScalar a = btScalar(across);
  btVector3 i{a, a, a};
  i[axis] = btScalar(along);
  return i;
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

  std::unique_ptr<btBoxShape> base_shape;
  std::unique_ptr<btSphereShape> foot_sphere;
  std::unique_ptr<btCapsuleShapeZ> shank_capsule;
  std::array<std::unique_ptr<btCompoundShape>, kLegs> foot_shapes;
  std::unique_ptr<btMultiBody> body;
  std::unique_ptr<btMultiBodyLinkCollider> base_collider;
  std::array<std::unique_ptr<btMultiBodyLinkCollider>, kLegs> foot_colliders;
  btVector3 foot_in_shank{0, 0, 0};  // foot centre in the shank link frame
  double min_h{0}, max_h{0};
  double foot_radius{0};  // m         // the height field's z range, m

  ~Bullet() {
    for (auto& c : foot_colliders)
      if (c) world.removeCollisionObject(c.get());
    if (base_collider) world.removeCollisionObject(base_collider.get());
    if (body) world.removeMultiBody(body.get());
    if (terrain) world.removeCollisionObject(terrain.get());
  }
};

RobotSimulation::RobotSimulation(const terrain::HeightMap& map, const RobotDescription& robot,
                                 const Options& options)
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
  // A range wider than the data keeps the shape's box non-degenerate on flat maps.
  const double min_h = lo - 1.0, max_h = hi + 1.0;
  b.min_h = min_h;
  b.max_h = max_h;
  b.terrain_shape = std::make_unique<btHeightfieldTerrainShape>(
      rows, cols, b.heights.data(), btScalar(min_h), btScalar(max_h), 2, false);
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

  // --- Robot.
  const Eigen::Vector3d& s = robot.base_size;
  const double mb = robot.base_mass;
  const btVector3 base_inertia(btScalar(mb * (s.y() * s.y() + s.z() * s.z()) / 12),
                               btScalar(mb * (s.x() * s.x() + s.z() * s.z()) / 12),
                               btScalar(mb * (s.x() * s.x() + s.y() * s.y()) / 12));
  b.body = std::make_unique<btMultiBody>(kJoints, btScalar(mb), base_inertia, false, false);
  btMultiBody& body = *b.body;
  const btQuaternion no_turn = btQuaternion::getIdentity();
  for (int leg = 0; leg < kLegs; ++leg) {
    const double side = robot.legs[leg].side();
    const int haa = 3 * leg, hfe = haa + 1, kfe = haa + 2;
    const btVector3 hip_half(0, btScalar(0.5 * side * robot.hip.length), 0);
    body.setupRevolute(haa, btScalar(robot.hip.mass),
                       CylinderInertia(robot.hip.mass, robot.hip.length, robot.hip.radius, 1), -1,
                       no_turn, btVector3(1, 0, 0), ToBt(robot.legs[leg].hip_position), hip_half,
                       true);
    const btVector3 thigh_half(0, 0, btScalar(-0.5 * robot.thigh.length));
    body.setupRevolute(hfe, btScalar(robot.thigh.mass),
                       CylinderInertia(robot.thigh.mass, robot.thigh.length, robot.thigh.radius, 2),
                       haa, no_turn, btVector3(0, 1, 0), hip_half, thigh_half, true);
    const btVector3 shank_half(0, 0, btScalar(-0.5 * robot.shank.length));
    body.setupRevolute(kfe, btScalar(robot.shank.mass),
                       CylinderInertia(robot.shank.mass, robot.shank.length, robot.shank.radius, 2),
                       hfe, no_turn, btVector3(0, 1, 0), thigh_half, shank_half, true);
  }
  b.foot_in_shank = btVector3(0, 0, btScalar(-0.5 * robot.shank.length));
  body.finalizeMultiDof();
  body.setCanSleep(false);
  body.setLinearDamping(0);
  body.setAngularDamping(0);
  body.setHasSelfCollision(false);
  b.world.addMultiBody(&body);

  b.base_shape = std::make_unique<btBoxShape>(ToBt(0.5 * s));
  b.base_shape->setMargin(btScalar(options_.margin));
  b.base_collider = std::make_unique<btMultiBodyLinkCollider>(&body, -1);
  b.base_collider->setCollisionShape(b.base_shape.get());
  b.base_collider->setUserIndex(kBaseIndex);
  b.base_collider->setFriction(btScalar(robot.foot_friction));
  b.world.addCollisionObject(b.base_collider.get(), kRobotGroup, kTerrainGroup);
  body.setBaseCollider(b.base_collider.get());

  b.foot_sphere = std::make_unique<btSphereShape>(btScalar(robot.foot_radius));
  b.foot_radius = robot.foot_radius;
  // The shank capsule runs from the knee to kShankGap above the foot centre,
  // so that only the foot sphere touches flat ground.
  const double capsule_length = robot.shank.length - kShankGap;
  if (options_.shank_colliders && capsule_length > 0.0)
    b.shank_capsule =
        std::make_unique<btCapsuleShapeZ>(btScalar(robot.shank.radius), btScalar(capsule_length));
  for (int leg = 0; leg < kLegs; ++leg) {
    b.foot_shapes[leg] = std::make_unique<btCompoundShape>(false, 1);
    btTransform local;
    local.setIdentity();
    local.setOrigin(b.foot_in_shank);
    b.foot_shapes[leg]->addChildShape(local, b.foot_sphere.get());
    if (b.shank_capsule) {
      btTransform along;
      along.setIdentity();
      along.setOrigin(btVector3(0, 0, btScalar(0.5 * kShankGap)));
      b.foot_shapes[leg]->addChildShape(along, b.shank_capsule.get());
    }
    auto& c = b.foot_colliders[leg];
    c = std::make_unique<btMultiBodyLinkCollider>(&body, 3 * leg + 2);
    c->setCollisionShape(b.foot_shapes[leg].get());
    c->setUserIndex(leg);
    c->setFriction(btScalar(robot.foot_friction));
    c->setRestitution(0);
    b.world.addCollisionObject(c.get(), kRobotGroup, kTerrainGroup);
    body.getLink(3 * leg + 2).m_collider = c.get();
  }
  Reset(Eigen::Vector3d(map.origin().x(), map.origin().y(), hi + 1.0), 0.0, JointVector::Zero());
}

RobotSimulation::~RobotSimulation() = default;

void RobotSimulation::Reset(const Eigen::Vector3d& position, double yaw, const JointVector& q) {
  Bullet& b = *bullet_;
  btMultiBody& body = *b.body;
  body.setBasePos(ToBt(position));
  // Bullet stores the world-to-base rotation.
  body.setWorldToBaseRot(btQuaternion(btVector3(0, 0, 1), btScalar(yaw)).inverse());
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
  clean(b.base_collider.get());
  for (auto& c : b.foot_colliders) clean(c.get());
  ReadState();
}

void RobotSimulation::SetFootFriction(double friction) {
  if (!(friction >= 0.0 && friction <= 10.0))
    STRIDE_THROW_INPUT("foot friction: expected a number in [0, 10], got " << friction);
  for (auto& c : bullet_->foot_colliders) c->setFriction(btScalar(friction));
}

void RobotSimulation::Step(const JointVector& torque, const Eigen::Vector3d& base_force) noexcept {
  btMultiBody& body = *bullet_->body;
  for (int i = 0; i < kJoints; ++i) body.addJointTorque(i, btScalar(torque[i]));
  body.addBaseForce(ToBt(base_force));
  const btScalar dt = btScalar(options_.time_step);
  bullet_->world.stepSimulation(dt, 1, dt);
  ++steps_;
  ReadState();
}

void RobotSimulation::ReadState() noexcept {
  const btMultiBody& body = *bullet_->body;
  state_.position = ToEigen(body.getBasePos());
  const btQuaternion r = body.getWorldToBaseRot().inverse();
  state_.orientation = Eigen::Quaterniond(r.w(), r.x(), r.y(), r.z());
  state_.linear_velocity = ToEigen(body.getBaseVel());
  state_.angular_velocity = ToEigen(body.getBaseOmega());
  for (int i = 0; i < kJoints; ++i) {
    state_.q[i] = body.getJointPos(i);
    state_.qd[i] = body.getJointVel(i);
  }
  state_.foot_contact.fill(false);
  state_.shank_contact.fill(false);
  state_.base_contact = false;
  btDispatcher& d = bullet_->dispatcher;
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
        // Foot or shank: by the distance of the point from the foot centre.
        const btVector3 at = side == 0 ? cp.getPositionWorldOnA() : cp.getPositionWorldOnB();
        const btVector3 centre = o->getWorldTransform() * bullet_->foot_in_shank;
        if ((at - centre).length() <= btScalar(bullet_->foot_radius + 0.005)) {
          state_.foot_contact[index] = true;
        } else {
          state_.shank_contact[index] = true;
        }
      }
    }
  }
}

std::array<Eigen::Vector3d, RobotDescription::kLegs> RobotSimulation::FootColliderPositions()
    const {
  std::array<Eigen::Vector3d, kLegs> out;
  for (int leg = 0; leg < kLegs; ++leg) {
    const btTransform& t = bullet_->foot_colliders[leg]->getWorldTransform();
    out[leg] = ToEigen(t * bullet_->foot_in_shank);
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
