#pragma once

// Runs a compiled section (graph.h) over the images of a workspace.

#include <cstdint>
#include <vector>

#include "graph.h"
#include "kernels.h"

namespace stride::inference {

/// Image of `c` channels, h x w at row stride `rs` spanning `npix` floats per
/// plane, in buffer `id` of `ws` (grown as needed).
Image Allocate(Workspace::Impl& ws, int id, int c, int h, int w, std::int64_t rs,
               std::int64_t npix);

/// Image of `c` channels, h x w, rows and planes without slack, in `sink`
/// (resized): Workspace::Impl::sink, the caller's FeatureMap values.
Image SinkImage(std::vector<float>& sink, int c, int h, int w);

/// Runs section `s` on `threads` threads; its input images are set in
/// ws.images. `edges` feeds a motion_features step (edge head only).
/// `bf16`: the steps marked Step::bf16 run their dot products in bf16
/// (k.conv_bf16 set, PackBf16 done).
void RunSection(const Section& s, Workspace::Impl& ws, const kernels::KernelTable& k, int threads,
                const float* edges, std::int64_t num_edges, int edges_value, bool bf16 = false);

}  // namespace stride::inference
