stride_add_test(terrain_test
  SOURCES feature_window_test.cc height_map_test.cc npz_test.cc terrain_generator_test.cc render_test.cc
  LIBS stride::terrain stride::opencv_core)
