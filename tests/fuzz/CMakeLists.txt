# libFuzzer targets (clang only; scripts/fuzz.sh configures and runs them).
# The project's own code is built with -fsanitize=fuzzer-no-link plus
# ASan/UBSan by the top-level IAKNN_FUZZ option; each target links the
# fuzzer's main.
foreach(t ngsim scenario suite network dataset checkpoint)
  add_executable(fuzz_${t} fuzz_${t}.cpp)
  target_link_options(fuzz_${t} PRIVATE -fsanitize=fuzzer)
endforeach()
target_link_libraries(fuzz_ngsim PRIVATE iaknn_core)
target_link_libraries(fuzz_scenario PRIVATE iaknn_sim)
target_link_libraries(fuzz_suite PRIVATE iaknn_sim)
target_link_libraries(fuzz_network PRIVATE iaknn_sim)
target_link_libraries(fuzz_dataset PRIVATE iaknn_core)
target_link_libraries(fuzz_checkpoint PRIVATE iaknn_predictor)
add_executable(fuzz_make_seeds make_seeds.cpp)
target_link_libraries(fuzz_make_seeds PRIVATE iaknn_predictor)
