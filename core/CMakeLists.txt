add_library(iaknn_core
  atomic_file.cpp
  checksum.cpp
  dataset.cpp
  chunk_worker.cpp
  h5_table.cpp
  heap_trim.cpp
  ngsim.cpp
  progress.cpp
  scene_window.cpp
  vehicle_state.cpp
  write_failure.cpp
  ${IAKNN_VERSION_CPP}
)
add_dependencies(iaknn_core iaknn_version)
target_include_directories(iaknn_core PUBLIC ${CMAKE_SOURCE_DIR} ${CMAKE_BINARY_DIR}/generated)
target_link_libraries(iaknn_core PUBLIC Eigen3::Eigen yaml-cpp PRIVATE hdf5::hdf5 OpenSSL::Crypto ZLIB::ZLIB Threads::Threads)
