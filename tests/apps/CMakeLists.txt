stride_add_test(cli_test SOURCES cli_test.cc LIBS stride::core)
add_dependencies(cli_test stride)
