add_subdirectory(kernels)
# Vision building blocks that need OpenCV but no engine: rectification + SGBM, the DNN
# segmentation runner, class tables.
alight_library(alight_vision ${CMAKE_CURRENT_SOURCE_DIR}/vision alight_kernels ${OpenCV_LIBS} yaml-cpp)
# Stages: thin adapters from engine ports to kernels.
alight_library(alight_stages ${CMAKE_CURRENT_SOURCE_DIR}
  alight_engine alight_vision alight_kernels alight_cloud_io ${OpenCV_LIBS})
