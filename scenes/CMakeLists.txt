add_library(scanbench_scenes
  MeshShapes.cpp
  RailProfile.cpp
  RailWorld.cpp
  RoadWorld.cpp
  TrackAlignment.cpp
  World.cpp
  WorldTruth.cpp
)
target_link_libraries(scanbench_scenes PUBLIC scanbench_core PRIVATE nlohmann_json::nlohmann_json TBB::tbb)
scanbench_target_options(scanbench_scenes)
