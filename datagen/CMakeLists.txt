# datagen: Bullet world, robot model, gait controller, disturbances, trial runner.
# Bullet is private to this module: no public header includes it.
find_package(Bullet REQUIRED)
find_package(OpenSSL REQUIRED)  # sha256 of dataset chunks
find_package(urdfdom REQUIRED)  # the robot's URDF
find_package(console_bridge REQUIRED)  # urdfdom's logger, silenced: stride reports errors itself

add_library(stride_datagen
  src/robot_model.cc
  src/leg_kinematics.cc
  src/robot_simulation.cc
  src/height_field_shape.cc
  src/terrain_perception.cc
  src/stance_forces.cc
  src/trot_controller.cc
  src/rollout.cc
  src/path_follower.cc
  src/rollout_report.cc
  src/acceptance.cc
  src/dataset_files.cc
  src/dataset_info.cc
  src/dataset_job.cc
)
add_library(stride::datagen ALIAS stride_datagen)
# Its vertices must equal Bullet's bit for bit (height_field_shape.h).
set_source_files_properties(src/height_field_shape.cc PROPERTIES COMPILE_OPTIONS -ffp-contract=off)
set_target_properties(stride_datagen PROPERTIES EXPORT_NAME datagen)
target_include_directories(stride_datagen PUBLIC
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include> $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
# Debian's BulletConfig gives paths relative to BULLET_ROOT_DIR.
target_include_directories(stride_datagen SYSTEM PRIVATE ${BULLET_ROOT_DIR}/${BULLET_INCLUDE_DIR})
target_include_directories(stride_datagen SYSTEM PRIVATE ${urdfdom_INCLUDE_DIRS})
target_compile_definitions(stride_datagen PRIVATE ${BULLET_DEFINITIONS})
target_link_libraries(stride_datagen
  PUBLIC stride::core stride::config stride::terrain Eigen3::Eigen nlohmann_json::nlohmann_json
  PRIVATE BulletDynamics BulletCollision LinearMath OpenSSL::Crypto ${urdfdom_LIBRARIES} console_bridge::console_bridge)

