add_subdirectory(kernels)
# Stages: thin adapters from engine ports to kernels.
alight_library(alight_stages ${CMAKE_CURRENT_SOURCE_DIR}
  alight_engine alight_kernels alight_cloud_io ${OpenCV_LIBS})
