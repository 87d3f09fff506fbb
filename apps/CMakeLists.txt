add_executable(iaknn
  main.cpp
  check_model_command.cpp
  common.cpp
  process_pool.cpp
  render_command.cpp
  suite_command.cpp
  run_command.cpp
  drive_command.cpp
  generate_command.cpp
  evaluate_command.cpp
  inspect_command.cpp
  networks_command.cpp
  sensors_command.cpp
  noise_response_command.cpp
  ngsim_windows_command.cpp
  realism_command.cpp
  calibrate_command.cpp
  simulate_command.cpp
  slurm.cpp
  train_command.cpp
  verify_command.cpp
  version_command.cpp
)
target_link_libraries(iaknn PRIVATE iaknn_core iaknn_sim iaknn_predictor iaknn_eval
                      CLI11::CLI11 spdlog::spdlog nlohmann_json::nlohmann_json NLopt::nlopt)
