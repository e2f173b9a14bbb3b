#include "height_field_shape.h"

#include <algorithm>

namespace stride::datagen {

HeightFieldShape::HeightFieldShape(int width, int length, const float* heights, btScalar min_height,
                                   btScalar max_height)
    : btHeightfieldTerrainShape(width, length, heights, min_height, max_height, 2, false) {
  blocks_x_ = (width - 1 + kBlock - 1) / kBlock;
  blocks_y_ = (length - 1 + kBlock - 1) / kBlock;
  block_min_.assign(static_cast<std::size_t>(blocks_x_) * blocks_y_, BT_LARGE_FLOAT);
  block_max_.assign(block_min_.size(), -BT_LARGE_FLOAT);
  // Block (bx, by) holds quads [bx K, (bx + 1) K) x [by K, (by + 1) K): the
  // vertices up to (bx + 1) K inclusive. A vertex on a block's edge counts in both.
  for (int y = 0; y < length; ++y)
    for (int x = 0; x < width; ++x) {
      const btScalar h = heights[static_cast<std::size_t>(y) * width + x];
      for (int by = std::max(0, (y - 1) / kBlock); by <= std::min(blocks_y_ - 1, y / kBlock); ++by)
        for (int bx = std::max(0, (x - 1) / kBlock); bx <= std::min(blocks_x_ - 1, x / kBlock);
             ++bx) {
          const std::size_t b = static_cast<std::size_t>(by) * blocks_x_ + bx;
          block_min_[b] = std::min(block_min_[b], h);
          block_max_[b] = std::max(block_max_[b], h);
        }
    }
}

void HeightFieldShape::processAllTriangles(btTriangleCallback* callback, const btVector3& aabb_min,
                                           const btVector3& aabb_max) const {
  if (m_upAxis != 2 || m_heightDataType != PHY_FLOAT || m_flipQuadEdges ||
      m_useDiamondSubdivision || m_useZigzagSubdivision || m_flipTriangleWinding) {
    btHeightfieldTerrainShape::processAllTriangles(callback, aabb_min, aabb_max);
    return;
  }
  // The quads under the box, as Bullet finds them: the box in grid units,
  // rounded to the nearest grid points, widened by one, clipped to the grid.
  const btVector3 inverse_scale(1.f / m_localScaling[0], 1.f / m_localScaling[1],
                                1.f / m_localScaling[2]);
  btVector3 local_min = aabb_min * inverse_scale;
  btVector3 local_max = aabb_max * inverse_scale;
  local_min += m_localOrigin;
  local_max += m_localOrigin;
  int q_min[3], q_max[3];
  quantizeWithClamp(q_min, local_min, 0);
  quantizeWithClamp(q_max, local_max, 1);
  const int start_x = std::max(0, q_min[0] - 1),
            end_x = std::min(m_heightStickWidth - 1, q_max[0] + 1);
  const int start_y = std::max(0, q_min[1] - 1),
            end_y = std::min(m_heightStickLength - 1, q_max[1] + 1);

  // Bullet's vertex, bit for bit: grid position and height about the local
  // origin, times the scaling (this file is compiled without FP contraction).
  const btScalar x0 = -m_width / btScalar(2.0), y0 = -m_length / btScalar(2.0);
  const btScalar oz = m_localOrigin.getZ(), sz = m_localScaling.getZ();
  const float* data = m_heightfieldDataFloat;
  const int stride = m_heightStickWidth;
  const auto vertex = [&](int x, int y, btVector3& v) {
    v.setValue(x0 + x, y0 + y, data[y * stride + x] - oz);
    v *= m_localScaling;
  };
  const Range box(aabb_min[2], aabb_max[2]);
  for (int y = start_y; y < end_y; ++y) {
    const std::size_t block_row = static_cast<std::size_t>(y / kBlock) * blocks_x_;
    for (int x = start_x; x < end_x;) {
      const int bx = x / kBlock, block_end = std::min(end_x, (bx + 1) * kBlock);
      // A vertex's height is (h - oz) sz, monotone in h: a box that the block's
      // height range misses misses every triangle of it, which Bullet's test
      // below would have dropped one by one.
      const btScalar a = (block_min_[block_row + bx] - oz) * sz;
      const btScalar b = (block_max_[block_row + bx] - oz) * sz;
      if (!Range(std::min(a, b), std::max(a, b)).overlaps(box)) {
        x = block_end;
        continue;
      }
      for (; x < block_end; ++x) {
        // The quad's two triangles, (x, y) (x, y+1) (x+1, y) then
        // (x+1, y) (x, y+1) (x+1, y+1), the second tested against the
        // whole quad's height range, as Bullet does.
        btVector3 v[3];
        vertex(x, y, v[0]);
        vertex(x, y + 1, v[1]);
        vertex(x + 1, y, v[2]);
        Range r(std::min({v[0][2], v[1][2], v[2][2]}), std::max({v[0][2], v[1][2], v[2][2]}));
        if (r.overlaps(box)) callback->processTriangle(v, 2 * x, y);
        v[0] = v[2];
        vertex(x + 1, y + 1, v[2]);
        r.min = btMin(r.min, v[2][2]);
        r.max = btMax(r.max, v[2][2]);
        if (r.overlaps(box)) callback->processTriangle(v, 2 * x + 1, y);
      }
    }
  }
}

}  // namespace stride::datagen
