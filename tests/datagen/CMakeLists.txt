stride_add_test(datagen_test
  SOURCES robot_model_test.cc leg_kinematics_test.cc robot_simulation_test.cc trot_controller_test.cc rollout_test.cc
  LIBS stride::datagen)
