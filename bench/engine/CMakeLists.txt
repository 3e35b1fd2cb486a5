# One benchmark program per bench_*.cpp file in this folder.
file(GLOB _benches CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/bench_*.cpp)
foreach(_src ${_benches})
  get_filename_component(_name ${_src} NAME_WE)
  alight_bench(${_name} SOURCES ${_src} DEPS alight_engine alight_engine_testing alight_alloc_counter)
endforeach()
