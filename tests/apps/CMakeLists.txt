stride_add_test(cli_test SOURCES cli_test.cc LIBS stride::core stride::terrain stride::opencv_core stride::opencv_imgcodecs)
add_dependencies(cli_test stride)
