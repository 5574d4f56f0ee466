#pragma once
/// Smooth value noise on a cubic lattice (the surfaces' mm-scale albedo texture): each lattice
/// corner holds a hashed value in [-1, 1), blended trilinearly. A pure function of the point, the
/// cell and the seed, so any thread or batch gives the same texture. The batched form computes
/// eight points at once with AVX2 where the CPU has it, bit for bit as the scalar one (the same
/// single-precision operations in the same order, no fused multiply-adds).
#include <Eigen/Core>
#include <cstdint>

namespace scanbench {

/// Value noise in [-1, 1) at p, on a lattice of 1 / inv_cell metres.
float valueNoise(const Eigen::Vector3f& p, float inv_cell, std::uint32_t seed);

/// out[i] = valueNoise({x[i], y[i], z[i]}, inv_cell, seed[i]) for i < n.
void valueNoiseBatch(const float* x, const float* y, const float* z, const std::uint32_t* seed, int n,
                     float inv_cell, float* out);

/// Whether valueNoiseBatch runs its AVX2 path on this CPU (for tests and benchmarks).
bool valueNoiseUsesAvx2();

}  // namespace scanbench
