// Fuzz target: the YAML configuration loaders (core/config.h and the options
// read through it): the robot file, terrain, rollout, planner and datagen
// configs. The first byte of the input picks the loader, the rest is the
// YAML text. The datagen config is read from a file (it names the others by
// path, relative to itself) in a directory of the harness's own, beside a
// link to the shipped configs/robots and copies of configs/terrain.yaml and
// configs/rollout.yaml.

#include <unistd.h>

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <string>

#include "fuzz_target.h"
#include "stride/core/config.h"
#include "stride/core/robot.h"
#include "stride/datagen/dataset_job.h"
#include "stride/datagen/rollout.h"
#include "stride/planner/planner.h"
#include "stride/terrain/terrain_generator.h"

namespace {

namespace fs = std::filesystem;

const fs::path& Directory() {
  static const fs::path dir = [] {
    std::string tmpl = (fs::temp_directory_path() / "stride-yaml-fuzz-XXXXXX").string();
    if (mkdtemp(tmpl.data()) == nullptr) std::abort();
    const fs::path d(tmpl), configs = fs::path(STRIDE_SOURCE_DIR) / "configs";
    fs::create_directory_symlink(configs / "robots", d / "robots");
    fs::copy_file(configs / "terrain.yaml", d / "terrain.yaml");
    fs::copy_file(configs / "rollout.yaml", d / "rollout.yaml");
    return d;
  }();
  return dir;
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  using stride::Config;
  if (size == 0) return 0;
  const int loader = data[0] % 5;
  const std::string text(reinterpret_cast<const char*>(data) + 1, size - 1);
  StrideFuzzRun("yaml_fuzz", [&] {
    switch (loader) {
      case 0:
        (void)stride::ParseRobot(Config::FromString(text, "robot.yaml"));
        break;
      case 1: {
        const Config root = Config::FromString(text, "terrain.yaml");
        (void)stride::terrain::TerrainOptions::FromConfig(root.Child("terrain"));
        root.RejectUnknownKeys();
        break;
      }
      case 2:
        (void)stride::datagen::RolloutOptions::FromConfig(Config::FromString(text, "rollout.yaml"));
        break;
      case 3: {
        const Config root = Config::FromString(text, "planner.yaml");
        (void)stride::planner::PlannerOptions::FromConfig(root.Child("planner"));
        root.RejectUnknownKeys();
        break;
      }
      default: {
        const fs::path path = Directory() / "datagen.yaml";
        {
          std::ofstream out(path, std::ios::binary | std::ios::trunc);
          out << text;
        }
        (void)stride::datagen::DatagenOptions::LoadFile(path.string());
        break;
      }
    }
  });
  return 0;
}

std::vector<std::vector<std::uint8_t>> StrideFuzzBuiltinSeeds() { return {}; }  // fuzz/corpus/yaml
