add_library(scanbench_core
  AtomicFile.cpp
  Calibration.cpp
  CameraModel.cpp
  ColorRegistration.cpp
  DepthExr.cpp
  ChangeDetector.cpp
  HeightFieldMesh.cpp
  LodChangeDetector.cpp
  MeshIo.cpp
  Metrics.cpp
  OrganizedCloud.cpp
  Pipeline.cpp
  PeerRegistration.cpp
  PointMap.cpp
  PoseGraph.cpp
  Pose.cpp
  Registration.cpp
  RoadDistress.cpp
  RoadProfile.cpp
  Roughness.cpp
  TumDataset.cpp
)
target_include_directories(scanbench_core PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(scanbench_core
  PUBLIC Eigen3::Eigen opencv_core opencv_imgproc opencv_imgcodecs
  PRIVATE opencv_features2d Ceres::ceres
  PRIVATE OpenEXR::OpenEXR
  PRIVATE TBB::tbb nanoflann::nanoflann ${PCL_LIBRARIES})
target_include_directories(scanbench_core SYSTEM PRIVATE ${PCL_INCLUDE_DIRS})
target_compile_definitions(scanbench_core PRIVATE ${PCL_DEFINITIONS})
scanbench_target_options(scanbench_core)
# The peers' PCL templates are compiled in this one translation unit (PCL_NO_PRECOMPILE): they
# run code built like ours, not Debian's baseline build (NOTES.md: 5-10x slower). GCC 12 warns
# falsely inside Eigen there.
set_source_files_properties(PeerRegistration.cpp PROPERTIES
  COMPILE_DEFINITIONS PCL_NO_PRECOMPILE
  COMPILE_OPTIONS "-Wno-array-bounds;-Wno-maybe-uninitialized;-Wno-use-after-free")
