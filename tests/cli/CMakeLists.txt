# End-to-end tests of the gonio executable: the command-line contract of docs (exit codes,
# one-line errors naming the file, results on stdout or in -o files) and whole pipelines.
gonio_add_test(gonio_cli_tests SOURCES test_cli.cpp LIBS gonio_core nlohmann_json::nlohmann_json)
target_compile_definitions(gonio_cli_tests PRIVATE GONIO_EXE="$<TARGET_FILE:gonio>")
add_dependencies(gonio_cli_tests gonio)

# `gonio acquire` end to end: calibration methods, options refused up front, Ctrl-C.
gonio_add_test(gonio_cli_acquire_tests SOURCES test_cli_acquire.cpp LIBS gonio_core)
target_compile_definitions(gonio_cli_acquire_tests PRIVATE GONIO_EXE="$<TARGET_FILE:gonio>")
add_dependencies(gonio_cli_acquire_tests gonio)

# Measured data to RGL .bsdf and ASTM files end to end: a three-channel session exported and read
# by the independent reader, info / convert / fit of .bsdf files, hostile files.
gonio_add_test(gonio_cli_rgl_tests SOURCES test_cli_rgl.cpp LIBS gonio_core
               nlohmann_json::nlohmann_json)
target_compile_definitions(gonio_cli_rgl_tests PRIVATE GONIO_EXE="$<TARGET_FILE:gonio>")
add_dependencies(gonio_cli_rgl_tests gonio)
