find_package(doctest REQUIRED)
include(doctest)

add_executable(topomatch_tests
  main.cpp
  test_assignment.cpp
  test_mesh.cpp
  test_io.cpp
  test_sampling.cpp
  test_voxelize.cpp
  test_field.cpp
  test_geodesic.cpp
  test_levels.cpp
  test_cli.cpp
  test_match.cpp
  test_biharmonic.cpp
  test_transfer.cpp
  test_refine.cpp
  test_evaluate.cpp
  test_decimate.cpp
  test_select.cpp
  test_method.cpp
  test_pictures.cpp
  test_viewer.cpp
  test_batch.cpp
  test_collection.cpp
  test_options.cpp)
target_link_libraries(topomatch_tests PRIVATE topomatch doctest::doctest nlohmann_json::nlohmann_json ZLIB::ZLIB)
target_compile_options(topomatch_tests PRIVATE ${TM_WARNINGS})
target_compile_definitions(topomatch_tests PRIVATE
  TOPOMATCH_CLI="$<TARGET_FILE:topomatch_cli>"
  TOPOMATCH_DATA_DIR="${PROJECT_SOURCE_DIR}/data"
  TOPOMATCH_FUZZ_DIR="${PROJECT_SOURCE_DIR}/tests/fuzz")
add_dependencies(topomatch_tests topomatch_cli)
# Test suites become ctest labels: "slow" marks the end-to-end runs the sanitized build leaves out.
# No ',' or ';' in test names: doctest 2.4.9 looks the labels up without escaping commas, and a
# ';' splits a name into two tests that match nothing. A test that runs no test case fails.
doctest_discover_tests(topomatch_tests ADD_LABELS 1 PROPERTIES FAIL_REGULAR_EXPRESSION "test cases: +0 [|]")

# The bad-input table: every case exits as it must with one line on stderr and leaves no file.
add_test(NAME bad_inputs COMMAND bash ${PROJECT_SOURCE_DIR}/tools/bad_inputs.sh $<TARGET_FILE:topomatch_cli>)

# The viewer's pages in headless Chromium (tools/browser_test.sh): skipped (77) without chromium
# or libjs-three, and failed then under CI=true; .ci/run installs both.
add_test(NAME browser COMMAND bash ${PROJECT_SOURCE_DIR}/tools/browser_test.sh $<TARGET_FILE:topomatch_cli>)
set_tests_properties(browser PROPERTIES LABELS slow SKIP_RETURN_CODE 77)

# Four shards at once on one field cache (no Slurm): each field solved once, merge = one process.
add_test(NAME concurrent_shards COMMAND bash ${PROJECT_SOURCE_DIR}/tools/test_shards.sh $<TARGET_FILE:topomatch_cli>)
set_tests_properties(concurrent_shards PROPERTIES LABELS slow)

# The Python module's tests (pytest). Left out only when the module is turned off
# (-DTOPOMATCH_PYTHON=OFF, as the sanitized build does); otherwise the test is there, and when
# the module was not built or pytest or numpy is missing it says so and is reported skipped
# (exit 77), or fails under CI=true: a suite that did not run is not a pass.
if(NOT TOPOMATCH_PYTHON STREQUAL "OFF")
  if(TARGET _topomatch)
    set(TM_PY_MODULE 1)
  else()
    set(TM_PY_MODULE 0)
  endif()
  if(NOT Python_EXECUTABLE)
    set(Python_EXECUTABLE python3)
  endif()
  add_test(NAME python COMMAND bash ${PROJECT_SOURCE_DIR}/tests/python/run.sh ${Python_EXECUTABLE} ${TM_PY_MODULE}
                                    ${PROJECT_SOURCE_DIR}/tests/python)
  set_tests_properties(python PROPERTIES SKIP_RETURN_CODE 77 ENVIRONMENT
    "PYTHONPATH=${CMAKE_BINARY_DIR}/python;TOPOMATCH_CLI=$<TARGET_FILE:topomatch_cli>;TOPOMATCH_DATA_DIR=${PROJECT_SOURCE_DIR}/data")
endif()

# The installed CMake package used by another project (find_package). Not in sanitized builds:
# the consumer is built without the sanitizers' runtime.
if(NOT CMAKE_CXX_FLAGS MATCHES "sanitize")
  add_test(NAME cmake_package COMMAND bash ${PROJECT_SOURCE_DIR}/tools/test_package.sh ${CMAKE_BINARY_DIR})
endif()
