#pragma once

// Bullet's float height field with a faster triangle query (private to
// datagen: Bullet stays out of public headers).
//
// btHeightfieldTerrainShape::processAllTriangles walks every quad under the
// query box, fetching each vertex through two virtual calls, and only then
// drops the triangles whose heights miss the box. A robot's base, hips and
// thighs query it every step from well above the ground, so most of the walk
// is wasted (measured: a third of a trial's time). This shape answers the
// same query with the same triangles, the same vertices (bit for bit) and the
// same order, so a simulation on it is bit-identical to one on Bullet's:
//  - a box above (or below) every vertex it covers, by a min/max over blocks
//    of the grid, gets no triangle at once;
//  - otherwise the walk reads the float heights directly.
// Configurations other than the one stride builds (z up, no flipped or
// diamond/zigzag edges, no flipped winding) fall back to Bullet's walk.

#include <BulletCollision/CollisionShapes/btHeightfieldTerrainShape.h>

#include <vector>

namespace stride::datagen {

class HeightFieldShape final : public btHeightfieldTerrainShape {
 public:
  /// Bullet's (width, length, float data[y * width + x], min, max, z up, no
  /// flipped edges) height field; `heights` must outlive the shape.
  /// @pre width, length >= 2 and no height is NaN.
  HeightFieldShape(int width, int length, const float* heights, btScalar min_height,
                   btScalar max_height);

  void processAllTriangles(btTriangleCallback* callback, const btVector3& aabb_min,
                           const btVector3& aabb_max) const override;

  /// Bullet's own walk, the reference the fast one must equal.
  void ProcessAllTrianglesBullet(btTriangleCallback* callback, const btVector3& aabb_min,
                                 const btVector3& aabb_max) const {
    btHeightfieldTerrainShape::processAllTriangles(callback, aabb_min, aabb_max);
  }

 private:
  // Quads per block side. A box covers a few blocks: 8 keeps the bound tight
  // for a 5 cm foot and cheap for a 1 m base on a 4 cm grid.
  static constexpr int kBlock = 8;
  int blocks_x_{0}, blocks_y_{0};
  // Raw height range of the vertices of the quads of each block, [by * blocks_x_ + bx].
  std::vector<btScalar> block_min_, block_max_;
};

}  // namespace stride::datagen
