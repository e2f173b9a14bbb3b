find_package(CLI11 REQUIRED)
stride_find_opencv(photo)

add_executable(stride
  main.cc
  common.cc
  terrain_command.cc
  map_command.cc
  scan_command.cc
  rollout_command.cc
  datagen_command.cc
  infer_command.cc
  evaluate_command.cc
  plan_command.cc
  plan_picture.cc
  replan_walk.cc
  navigate_command.cc
  ${PROJECT_SOURCE_DIR}/bench/rollout_bench.cc
  ${PROJECT_SOURCE_DIR}/bench/datagen_bench.cc
  ${PROJECT_SOURCE_DIR}/bench/plan_bench.cc
  ${PROJECT_SOURCE_DIR}/bench/replan_bench.cc
  ${PROJECT_SOURCE_DIR}/bench/navigate_bench.cc
  ${PROJECT_SOURCE_DIR}/bench/inpaint_bench.cc
  ${PROJECT_SOURCE_DIR}/bench/scan_bench.cc
  ${PROJECT_SOURCE_DIR}/bench/cloud_map_bench.cc
  ${PROJECT_SOURCE_DIR}/bench/mapping_bench.cc
)
target_link_libraries(stride PRIVATE
  stride::core stride::terrain stride::mapping stride::datagen stride::inference stride::planner stride::navigation
  stride::opencv_core stride::opencv_imgproc stride::opencv_imgcodecs  # map from-image reads images
  stride::opencv_photo  # stride bench inpaint's peer (Telea)
  CLI11::CLI11 nlohmann_json::nlohmann_json)

# stride bench infer runs the PyTorch peer through Debian's Python.
set_source_files_properties(infer_command.cc PROPERTIES COMPILE_DEFINITIONS
  "STRIDE_PYTHON_DEFAULT=\"${STRIDE_PYTHON}\";STRIDE_SOURCE_DEFAULT=\"${PROJECT_SOURCE_DIR}\"")
