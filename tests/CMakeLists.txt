find_package(GTest REQUIRED)
include(GoogleTest)

add_executable(scanbench_tests
  ChangeDetectorTest.cpp
  CliTest.cpp
  DatasetTest.cpp
  ExtrinsicCalibrationTest.cpp
  ColorCameraTest.cpp
  HeightFieldMeshTest.cpp
  KinectV2ModelTest.cpp
  MetricsTest.cpp
  OrganizedCloudTest.cpp
  PeerRegistrationTest.cpp
  RailCartTest.cpp
  RailWorldTest.cpp
  RealCaptureTest.cpp
  WorldWindowTest.cpp
  RoadTrailerTest.cpp
  RegistrationTest.cpp
  RoadWorldTest.cpp
  RoadDistressTest.cpp
  RoadProfileTest.cpp
  RoughnessTest.cpp
  ScenarioTest.cpp
  SweepTest.cpp
  TimeOfFlightTest.cpp
  TrackAlignmentTest.cpp
)
target_link_libraries(scanbench_tests PRIVATE scanbench_cli scanbench_ros GTest::gtest_main TBB::tbb)
target_compile_definitions(scanbench_tests PRIVATE
  SCANBENCH_EXE="$<TARGET_FILE:scanbench>"
  SCANBENCH_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
add_dependencies(scanbench_tests scanbench)
scanbench_target_options(scanbench_tests)
gtest_discover_tests(scanbench_tests DISCOVERY_TIMEOUT 60 PROPERTIES TIMEOUT 600)
