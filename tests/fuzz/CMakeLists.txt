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

# The tests that feed untrusted input to the readers, the loaders and the
# command line's refusals, built with this build's ASan/UBSan and run against
# this build's `iaknn` (scripts/sanitize-inputs.sh; CI). The libraries are
# the fuzz targets' own, so CI compiles little more than the tests and apps.
find_package(GTest REQUIRED)
add_executable(sanitized_input_tests
  ../core/ngsim_test.cpp ../core/dataset_test.cpp ../core/h5_table_test.cpp ../core/checksum_test.cpp
  ../core/atomic_file_test.cpp
  ../sim/scenario_test.cpp ../sim/suite_test.cpp ../sim/network_descriptor_test.cpp
  ../apps/cli_test.cpp)
target_link_libraries(sanitized_input_tests PRIVATE iaknn_core iaknn_sim hdf5::hdf5 ZLIB::ZLIB
                      nlohmann_json::nlohmann_json GTest::gmock GTest::gtest GTest::gtest_main)
target_compile_definitions(sanitized_input_tests PRIVATE
  IAKNN_TEST_DATA_DIR="${CMAKE_SOURCE_DIR}/tests/fixtures"
  IAKNN_BINARY="$<TARGET_FILE:iaknn>")
add_dependencies(sanitized_input_tests iaknn)
