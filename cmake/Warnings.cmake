# ilcan_warnings: an INTERFACE target every ilcan target links privately.
add_library(ilcan_warnings INTERFACE)
add_library(ilcan::warnings ALIAS ilcan_warnings)
target_compile_options(ilcan_warnings INTERFACE
  -Wall -Wextra -Wpedantic -Wshadow -Wconversion -Wsign-conversion -Wold-style-cast
  -Wnon-virtual-dtor -Woverloaded-virtual -Wcast-align -Wnull-dereference
  -Wdouble-promotion -Wformat=2 -Wimplicit-fallthrough
  # Designated initializers leave the other members at their defaults on purpose.
  -Wno-missing-field-initializers
  # GCC 12 reports false -Wrestrict positives inside std::string (GCC bug 105329).
  $<$<AND:$<CXX_COMPILER_ID:GNU>,$<VERSION_LESS:$<CXX_COMPILER_VERSION>,13>>:-Wno-restrict>)
install(TARGETS ilcan_warnings EXPORT ilcanTargets)
