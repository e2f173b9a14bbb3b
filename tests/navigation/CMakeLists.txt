# The closed loop (issue 15): plan, then walk the path; in-process and through the program.
stride_add_test(navigate_test
  SOURCES navigate_test.cc
  LIBS stride::navigation stride::terrain)
add_dependencies(navigate_test stride)

# The closed-loop benchmark (stride bench navigate): courses, records, summary.
stride_add_test(course_bench_test
  SOURCES course_bench_test.cc
  LIBS stride::navigation stride::datagen)
add_dependencies(course_bench_test stride)
