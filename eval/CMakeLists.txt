find_package(OpenCV REQUIRED COMPONENTS core imgproc imgcodecs videoio)
add_library(iaknn_eval
  frame_builder.cpp
  metrics.cpp
  online_run.cpp
  online_stages.cpp
  online_scorer.cpp
  drive.cpp
  drive_report.cpp
  planner.cpp
  prediction_log.cpp
  run_report.cpp
  suite_report.cpp
  plot.cpp
  renderer.cpp
  realism.cpp
  calibration.cpp
  traffic_realism.cpp
  traffic_stats.cpp
  window_scoring.cpp
)
target_include_directories(iaknn_eval PUBLIC ${OpenCV_INCLUDE_DIRS})
target_link_libraries(iaknn_eval PUBLIC iaknn_core iaknn_sim iaknn_predictor nlohmann_json::nlohmann_json
                      PRIVATE ${OpenCV_LIBS} spdlog::spdlog)
