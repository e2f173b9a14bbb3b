# A real single-node Slurm: installs slurm-wlm and munge when missing (root only), skipped elsewhere.
add_test(NAME slurm.integration
  COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/slurm_integration.sh $<TARGET_FILE:stride> ${PROJECT_SOURCE_DIR})
set_tests_properties(slurm.integration PROPERTIES SKIP_RETURN_CODE 77 TIMEOUT 600 RUN_SERIAL TRUE)
