# The Python module's pytest suite (tests/python/test_*.py), one ctest per file so that ctest runs
# them in parallel. Under the sanitizers the module is not built (CMakeLists.txt): one test says
# so and is reported as skipped, so the gap shows in every run.
if(TARGET gonio_python)
  file(GLOB python_tests CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/test_*.py)
  foreach(file IN LISTS python_tests)
    get_filename_component(stem ${file} NAME_WE)
    string(REGEX REPLACE "^test_" "" name ${stem})
    add_test(NAME python.${name}
             COMMAND ${GONIO_PYTHON_EXECUTABLE} -m pytest -q -p no:cacheprovider ${file}
             WORKING_DIRECTORY ${CMAKE_CURRENT_BINARY_DIR})
    set_tests_properties(python.${name} PROPERTIES TIMEOUT 900 ENVIRONMENT
      "PYTHONPATH=${PROJECT_BINARY_DIR}/python;GONIO_CLI=$<TARGET_FILE:gonio>;GONIO_SOURCE_DIR=${PROJECT_SOURCE_DIR};GONIO_BUILD_DIR=${PROJECT_BINARY_DIR};GONIO_PYTHON=${GONIO_PYTHON_EXECUTABLE};MPLBACKEND=Agg")
  endforeach()
  # The install test installs this build tree: it needs every installed target built.
  if(TEST python.install)
    set_tests_properties(python.install PROPERTIES RUN_SERIAL ON)
  endif()
else()
  add_test(NAME python.not_built_here
           COMMAND sh -c "echo 'the Python module is not built in this configuration (sanitizers or fuzzing: Debian python3 cannot load a sanitized extension); its tests run in the release preset'; exit 77")
  set_tests_properties(python.not_built_here PROPERTIES SKIP_RETURN_CODE 77)
endif()
