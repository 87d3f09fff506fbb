add_library(iaknn_sim
  libsumo_simulation.cpp
  net_file.cpp
  network.cpp
  road_frame.cpp
  ngsim_replay.cpp
  scenario.cpp
  calibration_params.cpp
  suite.cpp
  simulation.cpp
  sumo_inputs.cpp
  traci_simulation.cpp
  trajectory_recorder.cpp
  sensor.cpp
  window_builder.cpp
  window_export.cpp
)
target_include_directories(iaknn_sim PUBLIC ${SUMO_INCLUDE_DIR})
find_package(EXPAT REQUIRED)
target_link_libraries(iaknn_sim PUBLIC iaknn_core yaml-cpp PRIVATE EXPAT::EXPAT ${SUMO_LIBSUMO} ${SUMO_LIBTRACI})
add_dependencies(iaknn_sim networks)
