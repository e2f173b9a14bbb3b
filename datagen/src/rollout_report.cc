#include "stride/datagen/rollout_report.h"

#include <cmath>

namespace stride::datagen {
namespace {

nlohmann::json NumberOrNull(double v) {
  return std::isfinite(v) ? nlohmann::json(v) : nlohmann::json(nullptr);
}

}  // namespace

nlohmann::json RolloutReport(const RolloutResult& r, double time_limit) {
  nlohmann::json trials = nlohmann::json::array();
  for (const TrialResult& t : r.trials)
    trials.push_back({{"invalid_spawn", t.invalid_spawn},
                      {"outcome", OutcomeName(t.outcome)},
                      {"time", t.time},
                      {"energy", t.energy},
                      {"friction", t.friction},
                      {"pushes", t.pushes},
                      {"end",
                       {{"tilt", t.end.tilt},
                        {"speed", t.end.speed},
                        {"feet_in_contact", t.end.feet_in_contact}}},
                      {"max_joint_speed", t.max_joint_speed},
                      {"settle_slide", t.settle_slide},
                      {"steps", t.steps}});
  const double rtf = r.wall_time > 0 ? r.sim_time / r.wall_time : 0.0;
  return {{"invalid_spawn", r.invalid_spawn},
          {"trials", trials},
          {"labels",
           {{"time", NumberOrNull(r.labels.time)},
            {"energy", NumberOrNull(r.labels.energy)},
            {"risk", r.labels.risk},
            {"n_success", r.labels.n_success}}},
          {"time_limit", time_limit},
          {"sim",
           {{"steps", r.steps},
            {"sim_s", r.sim_time},
            {"wall_s", r.wall_time},
            {"real_time_factor", rtf}}}};
}

}  // namespace stride::datagen
