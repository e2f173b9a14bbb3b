#pragma once

// The result of `stride rollout --json` (and of the Python `stride.rollout`):
// each trial's outcome and end state, the labels and the simulation's cost.

#include <nlohmann/json.hpp>

#include "stride/datagen/rollout.h"

namespace stride::datagen {

/// {"invalid_spawn", "trials": [...], "labels": {time, energy, risk,
/// n_success}, "time_limit", "sim": {steps, sim_s, wall_s, real_time_factor}}.
/// Labels without a successful trial are null. Everything but "sim"'s wall_s
/// and real_time_factor is the same on every run with the same arguments.
/// `time_limit` is RolloutRunner::TimeLimit(start, goal) of the run, s.
nlohmann::json RolloutReport(const RolloutResult& result, double time_limit);

}  // namespace stride::datagen
