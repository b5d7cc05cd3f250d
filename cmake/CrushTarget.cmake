# Warning flags for crush's own targets only (never for generated or third-party code).
function(crush_target_warnings target)
  target_compile_options(${target} PRIVATE -Wall -Wextra -Wpedantic -Wshadow -Wconversion
                                           -Wno-sign-conversion -Wnon-virtual-dtor)
  if(CRUSH_WARNINGS_AS_ERRORS)
    target_compile_options(${target} PRIVATE -Werror)
  endif()
endfunction()

# A module library: include/crush/<name>/ public headers, src/<name>/ implementation.
function(crush_module name)
  cmake_parse_arguments(ARG "" "" "SOURCES;PUBLIC_DEPS;PRIVATE_DEPS" ${ARGN})
  add_library(crush_${name} ${ARG_SOURCES})
  add_library(crush::${name} ALIAS crush_${name})
  target_include_directories(crush_${name} PUBLIC ${PROJECT_SOURCE_DIR}/include)
  target_link_libraries(crush_${name} PUBLIC ${ARG_PUBLIC_DEPS} PRIVATE ${ARG_PRIVATE_DEPS})
  crush_target_warnings(crush_${name})
endfunction()
