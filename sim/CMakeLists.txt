add_library(iaknn_sim
  libsumo_simulation.cpp
  network.cpp
  ngsim_replay.cpp
  scenario.cpp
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
target_link_libraries(iaknn_sim PUBLIC iaknn_core yaml-cpp PRIVATE ${SUMO_LIBSUMO} ${SUMO_LIBTRACI})
add_dependencies(iaknn_sim networks)
