add_library(scanbench_core
  AtomicFile.cpp
  Calibration.cpp
  CalibrationFormats.cpp
  CameraModel.cpp
  ColorRegistration.cpp
  DepthExr.cpp
  ExtrinsicCalibration.cpp
  FrameSource.cpp
  MapBatches.cpp
  ChangeDetector.cpp
  HeightFieldMesh.cpp
  LodChangeDetector.cpp
  MeshIo.cpp
  Metrics.cpp
  OrganizedCloud.cpp
  PhotometricTexture.cpp
  Pipeline.cpp
  PeerRegistration.cpp
  PointMap.cpp
  PriorMap.cpp
  PoseGraph.cpp
  Pose.cpp
  Registration.cpp
  RoadDistress.cpp
  Rosbag.cpp
  RoadProfile.cpp
  Roughness.cpp
  TumDataset.cpp
)
target_include_directories(scanbench_core PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(scanbench_core
  PUBLIC Eigen3::Eigen opencv_core opencv_imgproc opencv_imgcodecs
  PRIVATE opencv_features2d Ceres::ceres
  PRIVATE OpenEXR::OpenEXR
  PRIVATE TBB::tbb nanoflann::nanoflann yaml-cpp ${PCL_LIBRARIES})
target_include_directories(scanbench_core SYSTEM PRIVATE ${PCL_INCLUDE_DIRS})
target_compile_definitions(scanbench_core PRIVATE ${PCL_DEFINITIONS})
scanbench_target_options(scanbench_core)
# The peers' PCL templates are compiled in this one translation unit (PCL_NO_PRECOMPILE): they
# run code built like ours, not Debian's baseline build (NOTES.md: 5-10x slower). GCC 12 warns
# falsely inside Eigen there.
set_source_files_properties(PeerRegistration.cpp PROPERTIES
  COMPILE_DEFINITIONS PCL_NO_PRECOMPILE
  COMPILE_OPTIONS "-Wno-array-bounds;-Wno-maybe-uninitialized;-Wno-use-after-free")
# ROS 1 bags through rosbag_storage (Debian's librosbag-storage-dev). Debian's rosbag_storage.pc
# requires a pluginlib.pc that Debian's (ROS 2) pluginlib does not ship, so the libraries and
# the ROS 2 headers bag.h pulls in are found here one by one, as one interface target.
add_library(scanbench_ros INTERFACE)
foreach(lib rosbag_storage roslz4 rostime cpp_common roscpp_serialization console_bridge boost_filesystem)
  find_library(SCANBENCH_LIB_${lib} ${lib} REQUIRED)
  target_link_libraries(scanbench_ros INTERFACE ${SCANBENCH_LIB_${lib}})
endforeach()
find_path(SCANBENCH_ROSBAG_INCLUDE rosbag/bag.h REQUIRED)
foreach(dir pluginlib class_loader rcutils rcpputils ament_index_cpp)
  target_include_directories(scanbench_ros SYSTEM INTERFACE /usr/include/${dir})
endforeach()
target_link_libraries(scanbench_core PRIVATE scanbench_ros)
