# Harness-level benchmark: whole SUMO runs, timed; prints ratios.
add_executable(harness_bench harness_bench.cpp)
target_link_libraries(harness_bench PRIVATE iaknn_sim)
add_dependencies(harness_bench iaknn)
