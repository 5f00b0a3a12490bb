# Time, text, errors, configuration, random draws, medians, the bounded queue.
orthofuse_add_library(
  NAME orthofuse_base
  SRCS config.cc input_error.cc io_error.cc text.cc time.cc
  PUBLIC_LINK Eigen3::Eigen yaml-cpp glog::glog
)
orthofuse_add_test(NAME core/base/time SRCS time_test.cc LINK orthofuse_base)
orthofuse_add_test(NAME core/base/config SRCS config_test.cc LINK orthofuse_base)
