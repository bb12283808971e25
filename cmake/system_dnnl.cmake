# The system oneDNN (Debian: libdnnl-dev) as an imported target of our own,
# hsure::dnnl, found from its header and library alone.
#
# Why not find_package(dnnl CONFIG): Debian builds oneDNN with its OpenCL GPU
# runtime, and the package's dnnl-config.cmake then calls find_package(OpenCL)
# as REQUIRED (QUIET does not soften it), while libdnnl-dev pulls in no OpenCL
# development files. A bare Debian 12 then fails at configure. The header and
# the shared library are all we use (CPU engine only), so finding them
# directly cannot break through another package's CMake logic again.
find_path(HSURE_DNNL_INCLUDE_DIR oneapi/dnnl/dnnl.hpp)
find_library(HSURE_DNNL_LIBRARY NAMES dnnl)
set(hsure_dnnl_FOUND OFF)
if(HSURE_DNNL_INCLUDE_DIR AND HSURE_DNNL_LIBRARY)
  set(hsure_dnnl_FOUND ON)
  file(STRINGS "${HSURE_DNNL_INCLUDE_DIR}/oneapi/dnnl/dnnl_version.h" _dnnl_version_lines
       REGEX "#define DNNL_VERSION_(MAJOR|MINOR|PATCH) ")
  set(hsure_dnnl_VERSION "")
  foreach(_part MAJOR MINOR PATCH)
    string(REGEX MATCH "DNNL_VERSION_${_part} ([0-9]+)" _match "${_dnnl_version_lines}")
    list(APPEND hsure_dnnl_VERSION "${CMAKE_MATCH_1}")
  endforeach()
  string(REPLACE ";" "." hsure_dnnl_VERSION "${hsure_dnnl_VERSION}")
  if(NOT TARGET hsure::dnnl)
    add_library(hsure::dnnl UNKNOWN IMPORTED GLOBAL)
    set_target_properties(hsure::dnnl PROPERTIES
      IMPORTED_LOCATION "${HSURE_DNNL_LIBRARY}"
      INTERFACE_INCLUDE_DIRECTORIES "${HSURE_DNNL_INCLUDE_DIR}")
  endif()
endif()
