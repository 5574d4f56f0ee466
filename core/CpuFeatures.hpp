#pragma once
/// Which instruction sets this CPU runs, for the passes that have a SIMD path besides their
/// scalar one (each checked bit for bit against it). The build targets baseline x86-64, so the
/// SIMD functions carry their own target attribute and run only where this says so.

namespace scanbench {

/// True on an x86-64 CPU with AVX2 (false on any other architecture or compiler).
inline bool cpuHasAvx2() {
#if defined(__x86_64__) && defined(__GNUC__)
  static const bool has = __builtin_cpu_supports("avx2");
  return has;
#else
  return false;
#endif
}

}  // namespace scanbench
