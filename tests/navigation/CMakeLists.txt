# The closed loop (issue 15): plan, then walk the path; in-process and through the program.
stride_add_test(navigate_test
  SOURCES navigate_test.cc
  LIBS stride::navigation stride::terrain)
add_dependencies(navigate_test stride)
