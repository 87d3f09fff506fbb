# Harness-level benchmark: whole SUMO runs, timed; prints ratios.
add_executable(harness_bench harness_bench.cpp)
target_link_libraries(harness_bench PRIVATE iaknn_sim)
add_dependencies(harness_bench iaknn)

# Predictor micro-benchmarks (Google Benchmark).
find_package(benchmark REQUIRED)
add_executable(model_bench model_bench.cpp)
target_link_libraries(model_bench PRIVATE iaknn_predictor benchmark::benchmark)

# Off-screen renderer: frames/s on one thread and video write cost (Google Benchmark).
find_package(OpenCV REQUIRED COMPONENTS core)
add_executable(render_bench render_bench.cpp)
target_link_libraries(render_bench PRIVATE iaknn_eval benchmark::benchmark ${OpenCV_LIBS})

# Online loop: real-time factor, harness overhead, time per stage.
add_executable(online_bench online_bench.cpp)
target_link_libraries(online_bench PRIVATE iaknn_eval iaknn_predictor)
add_dependencies(online_bench iaknn)

# Scale: cost against the work (vehicles, duration, cells, dataset size,
# road-path points) and the fitted exponent of each.
add_executable(scale_bench scale_bench.cpp)
target_link_libraries(scale_bench PRIVATE iaknn_sim iaknn_core nlohmann_json::nlohmann_json)
add_dependencies(scale_bench iaknn)

# Closed loop: `iaknn drive`'s loop with 20 egos and IaKNN, real-time factor.
add_executable(drive_bench drive_bench.cpp)
target_link_libraries(drive_bench PRIVATE iaknn_eval iaknn_predictor)
add_dependencies(drive_bench iaknn)
