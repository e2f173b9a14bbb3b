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

# The fast height-field query against Bullet's (datagen/src/height_field_shape.h):
# built from the source itself, since Bullet is private to stride::datagen.
stride_add_test(height_field_shape_test
  SOURCES height_field_shape_test.cc ${PROJECT_SOURCE_DIR}/datagen/src/height_field_shape.cc
  LIBS BulletCollision LinearMath)
target_include_directories(height_field_shape_test SYSTEM PRIVATE ${BULLET_ROOT_DIR}/${BULLET_INCLUDE_DIR})
target_compile_definitions(height_field_shape_test PRIVATE ${BULLET_DEFINITIONS})
set_source_files_properties(${PROJECT_SOURCE_DIR}/datagen/src/height_field_shape.cc
  TARGET_DIRECTORY height_field_shape_test PROPERTIES COMPILE_OPTIONS -ffp-contract=off)
