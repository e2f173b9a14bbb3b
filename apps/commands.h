#pragma once

// Each subcommand of the `stride` program lives in its own file and is
// registered here. A command parses its flags, calls a library and prints;
// it throws stride::InputError for bad input (exit 2) and anything else for
// an internal failure (exit 1). main.cc maps exceptions to exit codes.

#include <CLI/CLI.hpp>
#include <array>
#include <nlohmann/json.hpp>
#include <string>

namespace stride::app {

/// `stride terrain ...`
void RegisterTerrainCommand(CLI::App& root);

/// `stride map info ...`, `stride map from-cloud ...`, `stride bench from-cloud`
void RegisterMapCommand(CLI::App& root);

/// `stride scan ...` (a simulated depth sensor's cloud) and `stride bench scan`
void RegisterScanCommands(CLI::App& root);

/// `stride datagen ...`, `stride dataset info ...`, `stride bench datagen`
void RegisterDatagenCommands(CLI::App& root);

/// `stride evaluate ...`
void RegisterEvaluateCommand(CLI::App& root);

/// `stride plan ...`, `stride bench plan`, `stride bench inpaint`, `stride bench mapping`
void RegisterPlanCommand(CLI::App& root);

/// `stride infer ...` and `stride bench infer ...`
void RegisterInferCommands(CLI::App& root);

/// `stride navigate ...`
void RegisterNavigateCommand(CLI::App& root);

/// `stride rollout ...` and `stride bench rollout`
void RegisterRolloutCommands(CLI::App& root);

/// The `stride bench` group, created on first use; each module's benchmark
/// adds itself as a subcommand of it (`stride bench infer`, ...).
CLI::App& BenchCommand(CLI::App& root);

/// The CPU (first "model name" of /proc/cpuinfo), "unknown" elsewhere: every
/// benchmark figure names the CPU it was measured on.
std::string CpuModel();

/// CPU seconds this thread has used: on a shared machine it tells a
/// benchmark's own work from the time it spent waiting for a core.
double ThreadCpuSeconds();

/// Prints `value` as one line of JSON on stdout.
void PrintJson(const nlohmann::json& value);

/// Parses "x,y,yaw" (three finite numbers).
/// @throws InputError naming `flag` on anything else.
std::array<double, 3> ParsePose(const std::string& text, const std::string& flag);

}  // namespace stride::app
