find_package(Torch REQUIRED)
add_library(iaknn_predictor
  runtime.cpp
)
target_link_libraries(iaknn_predictor PUBLIC iaknn_core PRIVATE ${TORCH_LIBRARIES})
