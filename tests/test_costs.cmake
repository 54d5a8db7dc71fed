# Scheduling hints for ctest -j: the longest tests start first, so that a clean build (no
# Testing/Temporary/CTestCostData.txt yet) does not end with one long test running alone.
# Costs are seconds measured on an idle 2-core machine (plain build); only the order matters.
# Included by ctest after the discovered Catch2 tests (TEST_INCLUDE_FILES, CMakeLists.txt).
set_tests_properties("visibility: lookups on the classroom walls are continuous and follow the reference" PROPERTIES COST 80)
set_tests_properties("vulkan: parity fails on mutated copies of runtime.glsl" PROPERTIES COST 17)
set_tests_properties("checkpoint: a bake killed part-way (SIGKILL) resumes to the identical volume" PROPERTIES COST 16)
set_tests_properties("checkpoint: Ctrl-C stops within two seconds, says how to resume, and resumes identically" PROPERTIES COST 15)
set_tests_properties("vulkan: runtime.glsl on lavapipe matches the C++ runtime" PROPERTIES COST 13)
set_tests_properties("a rank killed mid-bake: the rerun with --resume continues from rank 0's checkpoint, byte for byte" PROPERTIES COST 11)
set_tests_properties("vulkan atlas: runtime_atlas.glsl on lavapipe matches rt::Atlas::sample" PROPERTIES COST 10)
set_tests_properties("viewer: Chromium's screenshots of the Cornell box match tprobe render's per decode, and the picker shows records" PROPERTIES COST 20)
set_tests_properties("viewer: two-rooms with the visibility test off shows the leak into room B that the test prevents" PROPERTIES COST 12)
set_tests_properties("viewer: a corrupt or missing file gives a message in the page, never a blank page" PROPERTIES COST 9)
set_tests_properties("vulkan specular: parity fails on mutated copies of runtime_specular.glsl" PROPERTIES COST 17)
set_tests_properties("vulkan specular: runtime_specular.glsl on lavapipe matches rt::Volume::sample_specular" PROPERTIES COST 15)
