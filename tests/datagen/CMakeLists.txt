stride_add_test(datagen_test
  SOURCES robot_model_test.cc leg_kinematics_test.cc robot_simulation_test.cc trot_controller_test.cc rollout_test.cc
          terrain_perception_test.cc stance_forces_test.cc
  LIBS stride::datagen)
# Its own executable: it does not wait for the other datagen tests to build,
# and it runs the stride binary (RolloutCommand.*).
stride_add_test(acceptance_test
  SOURCES acceptance_test.cc
  LIBS stride::datagen stride::terrain nlohmann_json::nlohmann_json)
add_dependencies(acceptance_test stride)

# The dataset job end to end, in-process and through the program.
stride_add_test(dataset_test
  SOURCES dataset_job_test.cc
  LIBS stride::datagen)
add_dependencies(dataset_test stride)

# The path follower (issue 15): its own executable, a few seconds of walking.
stride_add_test(path_follower_test
  SOURCES path_follower_test.cc
  LIBS stride::datagen)
