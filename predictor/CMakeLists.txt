# Torch-free: interface, baselines. Torch TUs: layers, models, checkpoint,
# factory, trainer, runtime (each costs ~20 s to compile).
add_library(iaknn_predictor
  baselines.cpp
  checkpoint.cpp
  factory.cpp
  kernels.cpp
  layers.cpp
  model_config.cpp
  models.cpp
  runtime.cpp
  torchscript.cpp
  trainer.cpp
)
target_link_libraries(iaknn_predictor PUBLIC iaknn_core ${TORCH_LIBRARIES} PRIVATE nlohmann_json::nlohmann_json)
# Vectorised inner loops (see kernels.h): neither flag changes a result.
set_source_files_properties(kernels.cpp PROPERTIES COMPILE_OPTIONS "-fno-math-errno;-fno-trapping-math;-ffp-contract=off")
