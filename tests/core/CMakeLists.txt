stride_add_test(core_test SOURCES config_test.cc random_test.cc robot_test.cc LIBS stride::core stride::config)
