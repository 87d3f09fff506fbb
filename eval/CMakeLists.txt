add_library(iaknn_eval
  traffic_stats.cpp
)
target_link_libraries(iaknn_eval PUBLIC iaknn_core iaknn_sim nlohmann_json::nlohmann_json)
