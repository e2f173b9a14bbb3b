find_package(CLI11 REQUIRED)

add_executable(stride
  main.cc
  common.cc
  terrain_command.cc
  map_command.cc
  rollout_command.cc
  datagen_command.cc
  ${PROJECT_SOURCE_DIR}/bench/rollout_bench.cc
  ${PROJECT_SOURCE_DIR}/bench/datagen_bench.cc
)
target_link_libraries(stride PRIVATE
  stride::core stride::terrain stride::datagen
  stride::opencv_core stride::opencv_imgproc
  CLI11::CLI11 nlohmann_json::nlohmann_json)

