add_library(scanbench_core
  AtomicFile.cpp
  Calibration.cpp
  CameraModel.cpp
  ColorRegistration.cpp
  DepthExr.cpp
  ChangeDetector.cpp
  MeshIo.cpp
  Metrics.cpp
  OrganizedCloud.cpp
  Pipeline.cpp
  PointMap.cpp
  Pose.cpp
  Registration.cpp
  Roughness.cpp
  TumDataset.cpp
)
target_include_directories(scanbench_core PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(scanbench_core
  PUBLIC Eigen3::Eigen opencv_core opencv_imgproc opencv_imgcodecs
  PRIVATE OpenEXR::OpenEXR
  PRIVATE TBB::tbb nanoflann::nanoflann ${PCL_LIBRARIES})
target_include_directories(scanbench_core SYSTEM PRIVATE ${PCL_INCLUDE_DIRS})
target_compile_definitions(scanbench_core PRIVATE ${PCL_DEFINITIONS})
scanbench_target_options(scanbench_core)
