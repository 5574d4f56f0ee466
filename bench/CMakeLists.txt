add_library(scanbench_cli STATIC Commands.cpp Experiments.cpp OutputDir.cpp ReportFiles.cpp RegistrationBias.cpp Scenario.cpp Sweep.cpp HtmlReport.cpp)
target_link_libraries(scanbench_cli
  PUBLIC scanbench_sim scanbench_scenes scanbench_core scanbench_capture
  PRIVATE yaml-cpp nlohmann_json::nlohmann_json TBB::tbb)
scanbench_target_options(scanbench_cli)

add_executable(scanbench main.cpp)
target_link_libraries(scanbench PRIVATE scanbench_cli CLI11::CLI11 TBB::tbb)
scanbench_target_options(scanbench)

# Benchmarks against peers in the same binary (Google Benchmark).
find_package(benchmark REQUIRED)
# Every registration method on the same frames; the peers' PCL templates are compiled in
# core/PeerRegistration.cpp (PCL_NO_PRECOMPILE), not Debian's baseline build.
# Open3D (Debian's libopen3d-dev 0.16) is the other peer, in the same binary.
find_package(Open3D REQUIRED)
find_package(OpenMP REQUIRED COMPONENTS CXX)
add_executable(registration_benchmark registration_benchmark.cpp Open3dPeers.cpp)
target_link_libraries(registration_benchmark PRIVATE scanbench_sim benchmark::benchmark TBB::tbb
  Open3D::Open3D OpenMP::OpenMP_CXX)
scanbench_target_options(registration_benchmark)

add_executable(sensor_benchmark sensor_benchmark.cpp)
target_link_libraries(sensor_benchmark PRIVATE scanbench_sim benchmark::benchmark TBB::tbb)
scanbench_target_options(sensor_benchmark)

add_executable(cart_benchmark cart_benchmark.cpp)
target_link_libraries(cart_benchmark PRIVATE scanbench_sim benchmark::benchmark)
scanbench_target_options(cart_benchmark)

add_executable(inspection_benchmark inspection_benchmark.cpp)
target_link_libraries(inspection_benchmark PRIVATE scanbench_core benchmark::benchmark)
scanbench_target_options(inspection_benchmark)
