find_package(CLI11 REQUIRED)
find_package(nlohmann_json 3 REQUIRED)

add_executable(stride
  main.cc
  common.cc
  terrain_command.cc
  map_command.cc
)
target_link_libraries(stride PRIVATE stride::core stride::terrain stride::opencv_core
  CLI11::CLI11 nlohmann_json::nlohmann_json)
