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
