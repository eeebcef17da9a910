# scripts/requirements lists everything the tree uses from outside (scripts/setup installs it):
# the check on the real tree, and on a small tree that uses what its list lacks, where the check
# must name each missing entry.
add_test(NAME setup.requirements_cover_the_tree
         COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/check_requirements.sh ${PROJECT_SOURCE_DIR})
add_test(NAME setup.requirements_check_names_what_is_missing
         COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/check_requirements.sh
                 ${CMAKE_CURRENT_SOURCE_DIR}/fixture)
set_tests_properties(setup.requirements_check_names_what_is_missing PROPERTIES
  PASS_REGULAR_EXPRESSION
  "cmake 'Unlisted'.*pkgconfig 'foo-1.0'.*command 'frobnicate'.*npm 'some-validator'")
