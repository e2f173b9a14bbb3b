# An external project built against an installed stride:
#   cmake -S examples/cpp -B build-example -DCMAKE_PREFIX_PATH=/usr/local
#   cmake --build build-example && build-example/plan_example
cmake_minimum_required(VERSION 3.22)
project(stride_example LANGUAGES CXX)

find_package(stride 0.1 CONFIG REQUIRED COMPONENTS terrain inference planner)
message(STATUS "stride ${stride_VERSION}, data in ${stride_DATA_DIR}")

add_executable(plan_example plan_example.cc)
target_compile_features(plan_example PRIVATE cxx_std_20)
target_link_libraries(plan_example PRIVATE stride::terrain stride::inference stride::planner)
# The shipped weights and robot file, where the package installed them; the
# program also takes another data directory as its argument.
target_compile_definitions(plan_example PRIVATE STRIDE_DATA_DIR="${stride_DATA_DIR}")
