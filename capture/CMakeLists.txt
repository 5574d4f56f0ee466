# A live Kinect v2 through libfreenect2 (`scanbench record`). libfreenect2 is not a Debian 12
# package: AUTO builds the recorder when its CMake config is found (an install of its source,
# e.g. -Dfreenect2_DIR=$HOME/freenect2/lib/cmake/freenect2), ON requires it, OFF leaves it out.
# Without it `scanbench record` exits 2 saying so.
set(SCANBENCH_WITH_FREENECT2 AUTO CACHE STRING "build the libfreenect2 recorder: AUTO, ON or OFF")
set_property(CACHE SCANBENCH_WITH_FREENECT2 PROPERTY STRINGS AUTO ON OFF)
add_library(scanbench_capture STATIC Freenect2Recorder.cpp)
target_link_libraries(scanbench_capture PUBLIC scanbench_core PRIVATE opencv_imgproc)
scanbench_target_options(scanbench_capture)
if(NOT SCANBENCH_WITH_FREENECT2 STREQUAL "OFF")
  if(SCANBENCH_WITH_FREENECT2 STREQUAL "ON")
    find_package(freenect2 REQUIRED)
  else()
    find_package(freenect2 QUIET)
  endif()
endif()
if(freenect2_FOUND)
  message(STATUS "libfreenect2 found: scanbench record is built")
  target_compile_definitions(scanbench_capture PRIVATE SCANBENCH_HAVE_FREENECT2)
  target_include_directories(scanbench_capture SYSTEM PRIVATE ${freenect2_INCLUDE_DIRS} ${freenect2_INCLUDE_DIR})
  target_link_libraries(scanbench_capture PRIVATE ${freenect2_LIBRARIES} ${freenect2_LIBRARY})
else()
  message(STATUS "libfreenect2 not found: scanbench record is off (SCANBENCH_WITH_FREENECT2=${SCANBENCH_WITH_FREENECT2})")
endif()
