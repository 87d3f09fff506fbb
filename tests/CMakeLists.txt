find_package(GTest REQUIRED)
include(GoogleTest)

# One gtest binary per library, mirroring the tree.
function(iaknn_test name)
  cmake_parse_arguments(T "" "" "SOURCES;LIBS" ${ARGN})
  add_executable(${name} ${T_SOURCES})
  target_link_libraries(${name} PRIVATE ${T_LIBS} GTest::gmock GTest::gtest GTest::gtest_main)
  target_compile_definitions(${name} PRIVATE
    IAKNN_TEST_DATA_DIR="${CMAKE_SOURCE_DIR}/tests/fixtures"
    IAKNN_BINARY="$<TARGET_FILE:iaknn>")
  # Sanitized binaries list their tests when ctest runs, under the
  # sanitizer options test.sh sets, not at build time without them.
  if(IAKNN_SANITIZE)
    set(discovery PRE_TEST)
  else()
    set(discovery POST_BUILD)
  endif()
  gtest_discover_tests(${name} DISCOVERY_TIMEOUT 60 DISCOVERY_MODE ${discovery}
                       PROPERTIES ENVIRONMENT "SUMO_HOME=/usr/share/sumo")
endfunction()

iaknn_test(core_tests SOURCES core/ngsim_test.cpp core/atomic_file_test.cpp core/dataset_test.cpp core/checksum_test.cpp
           core/h5_table_test.cpp core/heap_trim_test.cpp
           LIBS iaknn_core hdf5::hdf5 ZLIB::ZLIB nlohmann_json::nlohmann_json)
add_dependencies(core_tests iaknn)  # dataset_test runs `iaknn generate`
iaknn_test(sim_tests SOURCES sim/scenario_test.cpp sim/network_test.cpp sim/simulation_test.cpp
           sim/sensor_test.cpp sim/window_builder_test.cpp sim/window_export_test.cpp
           sim/suite_test.cpp sim/ngsim_replay_test.cpp sim/sensor_calibration_test.cpp
           sim/road_frame_test.cpp sim/network_descriptor_test.cpp sim/calibration_params_test.cpp
           LIBS iaknn_sim iaknn_eval)
find_package(OpenCV REQUIRED COMPONENTS core imgcodecs videoio)  # renderer_test decodes what it wrote
iaknn_test(eval_tests SOURCES eval/traffic_stats_test.cpp eval/renderer_test.cpp eval/online_test.cpp
           eval/metrics_test.cpp eval/realism_test.cpp eval/traffic_realism_test.cpp eval/calibration_test.cpp eval/plot_test.cpp
           eval/planner_test.cpp eval/drive_test.cpp
           LIBS iaknn_eval ${OpenCV_LIBS})
add_dependencies(eval_tests iaknn)  # realism_test runs `iaknn realism`
iaknn_test(apps_tests SOURCES apps/cli_test.cpp apps/models_test.cpp apps/run_test.cpp apps/drive_test.cpp apps/networks_test.cpp apps/calibrate_test.cpp
           LIBS iaknn_core iaknn_sim nlohmann_json::nlohmann_json ${OpenCV_LIBS})
add_dependencies(apps_tests iaknn)
iaknn_test(predictor_tests SOURCES predictor/fast_math_test.cpp predictor/kernels_test.cpp predictor/layers_test.cpp predictor/predictor_test.cpp predictor/trainer_test.cpp
           predictor/torchscript_test.cpp
           LIBS iaknn_predictor iaknn_core)

# The TorchScript contract and the Python path (examples/python), with
# Debian's python3-torch and python3-h5py: the smoke suite's data, then
# Python CV against the built-in cv, then train -> export -> run online.
set(IAKNN_PY_WORK ${CMAKE_BINARY_DIR}/tests-python)
foreach(part data cv example)
  add_test(NAME python.torchscript.${part}
           COMMAND bash ${CMAKE_SOURCE_DIR}/tests/python/torchscript_test.sh $<TARGET_FILE:iaknn> ${IAKNN_PY_WORK} ${part})
  set_tests_properties(python.torchscript.${part} PROPERTIES ENVIRONMENT "SUMO_HOME=/usr/share/sumo" TIMEOUT 600)
endforeach()
set_tests_properties(python.torchscript.data PROPERTIES FIXTURES_SETUP python_smoke_data)
set_tests_properties(python.torchscript.cv python.torchscript.example PROPERTIES FIXTURES_REQUIRED python_smoke_data)

# --slurm for real, on a single-node cluster on localhost (about a minute).
add_test(NAME slurm.local_cluster
         COMMAND bash ${CMAKE_SOURCE_DIR}/tests/slurm/slurm_test.sh $<TARGET_FILE:iaknn> ${CMAKE_BINARY_DIR}/tests-slurm)
set_tests_properties(slurm.local_cluster PROPERTIES ENVIRONMENT "SUMO_HOME=/usr/share/sumo" TIMEOUT 900
                     SKIP_RETURN_CODE 77 RUN_SERIAL TRUE)

# A disk that fills up during generate and run (a small tmpfs; needs root).
add_test(NAME reliability.full_disk
         COMMAND bash ${CMAKE_SOURCE_DIR}/tests/reliability/full_disk_test.sh $<TARGET_FILE:iaknn> ${CMAKE_BINARY_DIR}/tests-full-disk)
set_tests_properties(reliability.full_disk PROPERTIES ENVIRONMENT "SUMO_HOME=/usr/share/sumo" TIMEOUT 600
                     SKIP_RETURN_CODE 77)

# Every relative link and image in README.md and docs/ resolves; the checker
# itself must fail on a page with a missing file, image and anchor.
add_test(NAME docs.links COMMAND python3 ${CMAKE_SOURCE_DIR}/tests/docs/check_links.py ${CMAKE_SOURCE_DIR})
add_test(NAME docs.links_checker_finds_broken_links
         COMMAND python3 ${CMAKE_SOURCE_DIR}/tests/docs/check_links.py ${CMAKE_SOURCE_DIR}/tests/docs/broken)
set_tests_properties(docs.links_checker_finds_broken_links PROPERTIES
                     PASS_REGULAR_EXPRESSION "links: 2 passed, 3 failed \\(2 pages\\)")

# No function in apps/ core/ sim/ predictor/ eval/ over 100 lines (Universal
# Ctags; the allow-list in the script says why for each exception); the check
# itself must refuse a 102-line function.
add_test(NAME style.function_length
         COMMAND python3 ${CMAKE_SOURCE_DIR}/tests/style/check_function_length.py ${CMAKE_SOURCE_DIR})
add_test(NAME style.function_length_checker_finds_long_functions
         COMMAND python3 ${CMAKE_SOURCE_DIR}/tests/style/check_function_length.py ${CMAKE_SOURCE_DIR}/tests/style/long)
set_tests_properties(style.function_length_checker_finds_long_functions PROPERTIES
                     PASS_REGULAR_EXPRESSION "apps/long.cpp:tooLong \\(line 2\\): 102 lines.*function length: 1 passed, 1 failed")
