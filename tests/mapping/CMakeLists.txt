# Point-cloud files and the cloud-to-map step.
stride_add_test(mapping_cloud_test
  SOURCES point_cloud_test.cc cloud_mapper_test.cc
  LIBS stride::mapping stride::terrain)

# The simulated depth sensor and its ray caster.
stride_add_test(mapping_sensor_test
  SOURCES raycast_test.cc depth_sensor_test.cc
  LIBS stride::mapping stride::terrain)
