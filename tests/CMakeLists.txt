# Test support shared by every module's tests (tests/testing.h), and end-to-end tests.
if(NOT ORTHOFUSE_BUILD_TESTS)
  return()
endif()
orthofuse_add_library(
  NAME orthofuse_testing
  SRCS testing.cc
  PUBLIC_LINK orthofuse_base ${OpenCV_LIBS} GTest::gtest
)
# The SLAM end to end on simulated flights, scored against their truth.
orthofuse_add_test(NAME tests/slam_e2e SRCS slam_e2e_test.cc LINK orthofuse_slam orthofuse_sim orthofuse_eval
                   TIMEOUT 600)
# scripts/nightly.sh on three flights, one broken (tiny flights: about a minute on 2 cores).
if(TARGET orthofuse)
  add_test(NAME tests/nightly COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/nightly_test.sh $<TARGET_FILE:orthofuse>)
  set_tests_properties(tests/nightly PROPERTIES TIMEOUT 300)
endif()
