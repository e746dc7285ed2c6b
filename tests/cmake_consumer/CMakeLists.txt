# A trainer's build as CMake users write it: find_package(hemosph) on an installed hemosph, the
# imported targets, nothing else. `make check-install` configures it against a staged install
# (CMAKE_PREFIX_PATH), builds it and runs both programs (tests/install_test.sh).
cmake_minimum_required(VERSION 3.10)
project(hemosph_consumer LANGUAGES CXX)

find_package(hemosph 1.0 REQUIRED)
message(STATUS "hemosph ${hemosph_VERSION}: plugins in ${HEMOSPH_PLUGINDIR}, scenes in ${HEMOSPH_DATADIR}/scenes, "
        "render: ${hemosph_render_FOUND}")

# The shared library (what a trainer links), and the static one with its own dependencies.
add_executable(consumer consumer.cpp)
add_executable(consumer_static consumer.cpp)
target_link_libraries(consumer PRIVATE hemosph::hemosph)
target_link_libraries(consumer_static PRIVATE hemosph::hemosph_static)
foreach(t consumer consumer_static)
  target_compile_definitions(${t} PRIVATE "HEMOSPH_PLUGINDIR=\"${HEMOSPH_PLUGINDIR}\""
                                           "HEMOSPH_DATADIR=\"${HEMOSPH_DATADIR}\"")
endforeach()
if(TARGET hemosph::render)
  target_link_libraries(consumer PRIVATE hemosph::render)
  target_compile_definitions(consumer PRIVATE HAVE_HEMOSPH_RENDER)
endif()
