stride_add_test(datagen_test
  SOURCES leg_kinematics_test.cc robot_simulation_test.cc trot_controller_test.cc rollout_test.cc
  LIBS stride::datagen)

# The dataset job end to end, in-process and through the program.
stride_add_test(dataset_test
  SOURCES dataset_job_test.cc
  LIBS stride::datagen)
add_dependencies(dataset_test stride)
