# One place for per-target compile options.
function(scanbench_target_options target)
  target_compile_options(${target} PRIVATE -Wall -Wextra -Wpedantic -Wno-unused-parameter)
  target_compile_features(${target} PUBLIC cxx_std_17)
endfunction()
