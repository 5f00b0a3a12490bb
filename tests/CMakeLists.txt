# Test support shared by every module's tests (tests/testing.h), and end-to-end tests.
if(NOT ORTHOFUSE_BUILD_TESTS)
  return()
endif()
orthofuse_add_library(
  NAME orthofuse_testing
  SRCS testing.cc
  PUBLIC_LINK orthofuse_core GTest::gtest
)
# scripts/nightly.sh on three flights, one broken (real runs: a few minutes on 2 cores).
if(TARGET orthofuse)
  add_test(NAME tests/nightly COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/nightly_test.sh $<TARGET_FILE:orthofuse>)
  set_tests_properties(tests/nightly PROPERTIES TIMEOUT 1200)
endif()
