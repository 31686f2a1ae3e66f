cmake_minimum_required(VERSION 3.20)
project(topomatch VERSION 0.1.0 LANGUAGES CXX)

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
include(GNUInstallDirs)
include(CMakePackageConfigHelpers)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()
option(TOPOMATCH_TESTS "Build the tests" ON)

# TBB must be found before OpenVDB (its Find module defines TBB targets otherwise).
find_package(TBB CONFIG REQUIRED)
find_package(Eigen3 3.3 REQUIRED NO_MODULE)
find_package(OpenMesh REQUIRED)
find_package(CLI11 QUIET CONFIG)
find_package(nlohmann_json 3 REQUIRED)
# Spectra (header-only): the Lanczos eigen-solver for the biharmonic distance's eigenpairs.
find_package(spectra REQUIRED CONFIG)
# nanoflann (header-only): k-d trees; voxelize measures the maximal radius with one.
find_package(nanoflann REQUIRED CONFIG)
# zlib (zlib1g-dev, which OpenVDB's package brings): the report's thumbnails are PNGs.
find_package(ZLIB REQUIRED)
# Debian ships OpenVDB's Find module, not a config file.
find_path(OPENVDB_FINDMODULE_DIR FindOpenVDB.cmake
          PATHS /usr/lib/${CMAKE_LIBRARY_ARCHITECTURE}/cmake/OpenVDB
                /usr/lib/cmake/OpenVDB /usr/local/lib/cmake/OpenVDB /usr/share/cmake/OpenVDB)
if(OPENVDB_FINDMODULE_DIR)
  list(APPEND CMAKE_MODULE_PATH ${OPENVDB_FINDMODULE_DIR})
endif()
find_package(OpenVDB REQUIRED)

set(TM_WARNINGS -Wall -Wextra -Wno-maybe-uninitialized)

add_library(topomatch STATIC
  # the volume half: the shapes as voxels, their fields and level surfaces (docs/design.md §1)
  src/volume/voxelize.cpp
  src/volume/field.cpp
  src/volume/levels.cpp
  src/volume/select.cpp
  # the project's own test shapes; implicit solids are meshed through the volume half
  src/volume/shapes.cpp
  # the surface half: matching, the dense map and its refinement on meshes
  src/surface/sampling.cpp
  src/surface/geodesic.cpp
  src/surface/biharmonic.cpp
  src/surface/decimate.cpp
  src/surface/assignment.cpp
  src/surface/match.cpp
  src/surface/transfer.cpp
  src/surface/refine.cpp
  src/surface/evaluate.cpp
  # the pipeline: the method's stages in order, its options, many pairs
  src/pipeline/method.cpp
  src/pipeline/options.cpp
  src/pipeline/batch.cpp
  src/pipeline/collection.cpp
  src/pipeline/consistent_batch.cpp
  # files in and out: meshes, maps and landmarks, the atomic-write rule, coloured meshes
  src/io/io.cpp
  src/io/mapio.cpp
  src/io/pictures.cpp
  # what a result is, for people and machines: JSON reports, the viewer's pages
  src/report/report.cpp
  src/report/viewer.cpp
  # what every stage shares: the mesh and its topology, progress
  src/core/mesh.cpp
  src/core/progress.cpp)
target_include_directories(topomatch PUBLIC $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>
                                            $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
target_link_libraries(topomatch PUBLIC OpenVDB::openvdb TBB::tbb Eigen3::Eigen nlohmann_json::nlohmann_json
                      PRIVATE OpenMeshCore Spectra::Spectra nanoflann::nanoflann ZLIB::ZLIB)
target_compile_options(topomatch PRIVATE ${TM_WARNINGS})
# Position-independent: the Python module links it into a shared object.
set_target_properties(topomatch PROPERTIES POSITION_INDEPENDENT_CODE ON)

add_executable(topomatch_cli src/cli/main.cpp)
set_target_properties(topomatch_cli PROPERTIES OUTPUT_NAME topomatch)
target_link_libraries(topomatch_cli PRIVATE topomatch nlohmann_json::nlohmann_json)
if(TARGET CLI11::CLI11)
  target_link_libraries(topomatch_cli PRIVATE CLI11::CLI11)
endif()
target_compile_options(topomatch_cli PRIVATE ${TM_WARNINGS})
install(TARGETS topomatch_cli RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})

# The CMake package: find_package(topomatch) in another project gives topomatch::topomatch
# (the static library, its headers and its dependencies, found by topomatchConfig.cmake).
install(TARGETS topomatch EXPORT topomatchTargets ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR})
install(DIRECTORY include/topomatch DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})
set(TM_CMAKE_DIR ${CMAKE_INSTALL_LIBDIR}/cmake/topomatch)
install(EXPORT topomatchTargets NAMESPACE topomatch:: DESTINATION ${TM_CMAKE_DIR})
configure_package_config_file(cmake/topomatchConfig.cmake.in ${CMAKE_BINARY_DIR}/topomatchConfig.cmake
                              INSTALL_DESTINATION ${TM_CMAKE_DIR})
write_basic_package_version_file(${CMAKE_BINARY_DIR}/topomatchConfigVersion.cmake COMPATIBILITY SameMinorVersion)
install(FILES ${CMAKE_BINARY_DIR}/topomatchConfig.cmake ${CMAKE_BINARY_DIR}/topomatchConfigVersion.cmake
        DESTINATION ${TM_CMAKE_DIR})

add_executable(make_shapes tools/make_shapes.cpp)
target_link_libraries(make_shapes PRIVATE topomatch)
add_executable(render_mesh tools/render_mesh.cpp)
target_link_libraries(render_mesh PRIVATE topomatch)
add_executable(refine_dev tools/refine_dev.cpp)
target_link_libraries(refine_dev PRIVATE topomatch)
add_executable(diagnose_anchors tools/diagnose_anchors.cpp)
target_link_libraries(diagnose_anchors PRIVATE topomatch)
target_compile_options(diagnose_anchors PRIVATE ${TM_WARNINGS})

# The Python module (pybind11; Debian's pybind11-dev, python3-dev, python3-numpy): the package
# topomatch in build/python (PYTHONPATH=build/python), installed into the prefix's
# lib/python3.X/dist-packages. Debian's own python3 is preferred: one that comes first on PATH
# may lack numpy. AUTO: built when pybind11 and Python are found.
set(TOPOMATCH_PYTHON AUTO CACHE STRING "Build the Python module: ON, OFF or AUTO")
if(NOT TOPOMATCH_PYTHON STREQUAL "OFF")
  if(NOT DEFINED Python_EXECUTABLE AND EXISTS /usr/bin/python3)
    set(Python_EXECUTABLE /usr/bin/python3)
  endif()
  set(PYBIND11_FINDPYTHON ON)
  if(TOPOMATCH_PYTHON STREQUAL "ON")
    find_package(pybind11 CONFIG REQUIRED)
  else()
    find_package(pybind11 CONFIG QUIET)
  endif()
endif()
if(pybind11_FOUND AND NOT TOPOMATCH_PYTHON STREQUAL "OFF")
  pybind11_add_module(_topomatch MODULE python/module.cpp)
  target_link_libraries(_topomatch PRIVATE topomatch nlohmann_json::nlohmann_json)
  target_compile_options(_topomatch PRIVATE ${TM_WARNINGS})
  # pybind11 links the module with -flto, whose link then warns "using serial compilation of
  # N LTRANS jobs"; -flto=auto runs them in parallel, without the warning.
  if(CMAKE_CXX_COMPILER_ID STREQUAL "GNU")
    target_link_options(_topomatch PRIVATE -flto=auto)
  endif()
  set(TM_PYTHON_DIR ${CMAKE_BINARY_DIR}/python/topomatch)
  set_target_properties(_topomatch PROPERTIES LIBRARY_OUTPUT_DIRECTORY ${TM_PYTHON_DIR})
  add_custom_command(OUTPUT ${TM_PYTHON_DIR}/__init__.py
    COMMAND ${CMAKE_COMMAND} -E copy ${PROJECT_SOURCE_DIR}/python/topomatch/__init__.py ${TM_PYTHON_DIR}/__init__.py
    DEPENDS ${PROJECT_SOURCE_DIR}/python/topomatch/__init__.py)
  add_custom_target(topomatch_python_files ALL DEPENDS ${TM_PYTHON_DIR}/__init__.py)
  execute_process(COMMAND ${Python_EXECUTABLE} -c
    "import sys; print('lib/python%d.%d/' % sys.version_info[:2] + ('dist-packages' if any(p.endswith('dist-packages') for p in sys.path) else 'site-packages'))"
    OUTPUT_VARIABLE TM_PYTHON_SITE OUTPUT_STRIP_TRAILING_WHITESPACE)
  set(TOPOMATCH_PYTHON_INSTALL_DIR ${TM_PYTHON_SITE} CACHE STRING "Where the Python package goes, under the prefix")
  install(TARGETS _topomatch LIBRARY DESTINATION ${TOPOMATCH_PYTHON_INSTALL_DIR}/topomatch)
  install(FILES python/topomatch/__init__.py DESTINATION ${TOPOMATCH_PYTHON_INSTALL_DIR}/topomatch)
  message(STATUS "topomatch: the Python module for ${Python_EXECUTABLE}, installed into PREFIX/${TOPOMATCH_PYTHON_INSTALL_DIR}")
endif()

if(TOPOMATCH_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()

# libFuzzer targets for the readers (clang only), built from just the sources they need:
#   cmake -S . -B build-fuzz -DCMAKE_CXX_COMPILER=clang++ -DTOPOMATCH_FUZZ=ON -DTOPOMATCH_TESTS=OFF
option(TOPOMATCH_FUZZ "Build the libFuzzer targets (clang)" OFF)
if(TOPOMATCH_FUZZ)
  set(TM_FUZZ_FLAGS -fsanitize=fuzzer,address,undefined -fno-omit-frame-pointer -g)
  add_executable(fuzz_mesh tests/fuzz/fuzz_mesh.cpp src/io/io.cpp src/core/mesh.cpp)
  target_link_libraries(fuzz_mesh PRIVATE OpenMeshCore Eigen3::Eigen)
  add_executable(fuzz_vdb tests/fuzz/fuzz_vdb.cpp src/volume/field.cpp src/io/io.cpp src/core/mesh.cpp src/volume/voxelize.cpp)
  target_link_libraries(fuzz_vdb PRIVATE OpenVDB::openvdb TBB::tbb Eigen3::Eigen OpenMeshCore nanoflann::nanoflann)
  foreach(t fuzz_mesh fuzz_vdb)
    target_include_directories(${t} PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/include)
    target_compile_options(${t} PRIVATE ${TM_FUZZ_FLAGS})
    target_link_options(${t} PRIVATE ${TM_FUZZ_FLAGS})
  endforeach()
endif()
