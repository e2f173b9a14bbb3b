stride_add_test(planner_test
  SOURCES map_processing_test.cc planner_test.cc reachability_test.cc shared_cost_model_test.cc
  LIBS stride::planner)
