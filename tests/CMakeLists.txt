find_package(GTest REQUIRED)
include(GoogleTest)

add_executable(cg_tests
  test_lammps_dump.cpp
  test_registry.cpp
)
target_link_libraries(cg_tests PRIVATE cg_lib cg_warnings GTest::gtest_main)
target_compile_definitions(cg_tests PRIVATE CG_DATA_DIR="${PROJECT_SOURCE_DIR}/data-small"
                                            CG_TEST_TMP="${CMAKE_CURRENT_BINARY_DIR}/tmp")
gtest_discover_tests(cg_tests DISCOVERY_TIMEOUT 60)
