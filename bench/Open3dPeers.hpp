#pragma once
/// Open3D 0.16's point-to-plane ICP and generalized ICP on a rig frame pair, for the
/// registration benchmark (peers measured in the same binary as ours and PCL's).
#include "core/PeerRegistration.hpp"

namespace scanbench {

enum class Open3dMethod { kPointToPlane, kGeneralized };

/// Pose of `source` fitting `target` (as registerPeer): both rigs' points with our normals in
/// their cart frames, Open3D's 1 cm voxel down-sampling, 2 cm correspondence gate, 50
/// iterations; judged by evaluateToFrame with `verdict`. `threads` bounds Open3D's OpenMP.
RegistrationResult registerOpen3d(Open3dMethod method, const RigView& source, const RigView& target,
                                  const Eigen::Isometry3d& T_map_cart_target,
                                  const Eigen::Isometry3d& T_map_cart_init, int threads,
                                  const IcpOptions& verdict, int* source_points = nullptr);

}  // namespace scanbench
