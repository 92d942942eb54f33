# One warning set for all of camtrack's own code: the firmware, the HAL, the
# Linux platform, the programs, the benchmark and the tests.
#
# -Werror is an option, off by default, so that a newer compiler with a new
# warning does not break a user's build; CI (toolchain/test-all.sh) turns it on.
option(CAMTRACK_WERROR "Treat compiler warnings as errors (CI turns this on)" OFF)

set(CAMTRACK_WARNINGS -Wall -Wextra -Wshadow -Wconversion -Wsign-conversion)
if(CAMTRACK_WERROR)
  list(APPEND CAMTRACK_WARNINGS -Werror)
endif()

# camtrack_apply_warnings(DIR): every compiled target defined in DIR and below
# gets the warning set.  Called once from the top level after every
# add_subdirectory, so a new target cannot be forgotten.  Third-party headers
# come in through imported targets (SYSTEM includes) and stay quiet.
function(camtrack_apply_warnings dir)
  get_property(_targets DIRECTORY ${dir} PROPERTY BUILDSYSTEM_TARGETS)
  foreach(_t IN LISTS _targets)
    get_target_property(_type ${_t} TYPE)
    if(_type MATCHES "^(STATIC_LIBRARY|SHARED_LIBRARY|MODULE_LIBRARY|OBJECT_LIBRARY|EXECUTABLE)$")
      target_compile_options(${_t} PRIVATE ${CAMTRACK_WARNINGS})
    endif()
  endforeach()
  get_property(_subdirs DIRECTORY ${dir} PROPERTY SUBDIRECTORIES)
  foreach(_d IN LISTS _subdirs)
    camtrack_apply_warnings(${_d})
  endforeach()
endfunction()
