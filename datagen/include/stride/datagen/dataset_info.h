#pragma once

// `stride dataset info`: what a dataset directory holds, verified.

#include <nlohmann/json.hpp>
#include <string>

namespace stride::datagen {

/// Reads DIR/manifest.json and every chunk: planned against complete, each
/// chunk's sha256 against the manifest, label statistics (per terrain type:
/// risk mean, time and energy quantiles; risk against difficulty; time and
/// energy histograms), the physics version (null if the manifest predates it),
/// invalid spawns (`invalid_spawns`: redraws in all, samples that needed one,
/// and whether a per-sample count saturated at 255; null when a chunk has no
/// `spawn_redraws` array) and, with num_shards > 0, chunks done of chunks
/// owned per shard.
/// @throws InputError if DIR has no readable manifest.
nlohmann::json InspectDataset(const std::string& directory, int num_shards = 0);

}  // namespace stride::datagen
