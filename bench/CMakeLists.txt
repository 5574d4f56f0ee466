add_library(scanbench_cli STATIC Commands.cpp Experiments.cpp OutputDir.cpp Scenario.cpp)
target_link_libraries(scanbench_cli
  PUBLIC scanbench_sim scanbench_scenes scanbench_core
  PRIVATE yaml-cpp nlohmann_json::nlohmann_json)
scanbench_target_options(scanbench_cli)

add_executable(scanbench main.cpp)
target_link_libraries(scanbench PRIVATE scanbench_cli CLI11::CLI11)
scanbench_target_options(scanbench)

# Benchmarks against peers in the same binary (Google Benchmark).
find_package(benchmark REQUIRED)
find_package(PCL 1.13 REQUIRED COMPONENTS common filters registration)
add_executable(registration_benchmark registration_benchmark.cpp)
target_link_libraries(registration_benchmark PRIVATE scanbench_sim benchmark::benchmark TBB::tbb ${PCL_LIBRARIES})
target_include_directories(registration_benchmark SYSTEM PRIVATE ${PCL_INCLUDE_DIRS})
# PCL's templates compiled here (PCL_NO_PRECOMPILE): the peer runs code built like ours, not
# Debian's baseline build (NOTES.md: 5-10x slower). GCC 12 warns falsely inside Eigen there.
target_compile_definitions(registration_benchmark PRIVATE ${PCL_DEFINITIONS} PCL_NO_PRECOMPILE)
scanbench_target_options(registration_benchmark)
target_compile_options(registration_benchmark PRIVATE -Wno-array-bounds)

add_executable(sensor_benchmark sensor_benchmark.cpp)
target_link_libraries(sensor_benchmark PRIVATE scanbench_sim benchmark::benchmark TBB::tbb)
scanbench_target_options(sensor_benchmark)

add_executable(cart_benchmark cart_benchmark.cpp)
target_link_libraries(cart_benchmark PRIVATE scanbench_sim benchmark::benchmark)
scanbench_target_options(cart_benchmark)
