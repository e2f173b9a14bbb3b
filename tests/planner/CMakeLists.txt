stride_add_test(planner_test
  SOURCES map_processing_test.cc planner_test.cc reachability_test.cc replan_test.cc shared_cost_model_test.cc
  LIBS stride::planner)

# Issue 14, item 4: the same path on a map 100 m higher (exports a raw-height network with Python).
stride_add_test(height_offset_test
  SOURCES height_offset_test.cc
  LIBS stride::planner stride::inference stride::terrain)

# Planning on sensed maps (simulated sensor -> mapper -> planner) through `stride bench mapping`.
stride_add_test(sensed_map_test
  SOURCES sensed_map_test.cc
  LIBS stride::core nlohmann_json::nlohmann_json)

# MotionCost::UpdateMap: the incremental map pass answers as SetMap does (shipped weights).
stride_add_test(incremental_cost_test
  SOURCES incremental_cost_test.cc
  LIBS stride::planner stride::terrain)
