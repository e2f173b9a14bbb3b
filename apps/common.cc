#include <time.h>

#include <cmath>
#include <cstdlib>
#include <fstream>
#include <iostream>
#include <sstream>
#include <string>

#include "commands.h"
#include "stride/core/error.h"

namespace stride::app {

CLI::App& BenchCommand(CLI::App& root) {
  for (CLI::App* sub : root.get_subcommands([](CLI::App*) { return true; }))
    if (sub->get_name() == "bench") return *sub;
  CLI::App* bench = root.add_subcommand(
      "bench", "Benchmarks: timings and ratios against a peer measured in the same run");
  bench->require_subcommand(1);
  return *bench;
}

void PrintJson(const nlohmann::json& value) { std::cout << value.dump() << std::endl; }

std::array<double, 3> ParsePose(const std::string& text, const std::string& flag) {
  std::array<double, 3> pose{};
  std::stringstream in(text);
  std::string item;
  int n = 0;
  while (std::getline(in, item, ',')) {
    char* end = nullptr;
    const double v = std::strtod(item.c_str(), &end);
    if (n >= 3 || item.empty() || end != item.c_str() + item.size() || !std::isfinite(v))
      STRIDE_THROW_INPUT(flag << ": expected x,y,yaw (three finite numbers), got '" << text << "'");
    pose[n++] = v;
  }
  if (n != 3)
    STRIDE_THROW_INPUT(flag << ": expected x,y,yaw (three finite numbers), got '" << text << "'");
  return pose;
}

std::string CpuModel() {
  std::ifstream in("/proc/cpuinfo");
  for (std::string line; std::getline(in, line);) {
    if (line.rfind("model name", 0) != 0) continue;
    const std::size_t colon = line.find(':');
    if (colon == std::string::npos) break;
    const std::size_t begin = line.find_first_not_of(" \t", colon + 1);
    return begin == std::string::npos ? "unknown" : line.substr(begin);
  }
  return "unknown";
}

double ThreadCpuSeconds() {
  timespec t{};
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &t);
  return static_cast<double>(t.tv_sec) + 1e-9 * static_cast<double>(t.tv_nsec);
}

}  // namespace stride::app
