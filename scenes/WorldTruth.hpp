#pragma once
/// Ground truth files of a world (shared/DESIGN.md "Files"): truth/defects.json,
/// truth/world.json and, for roads, truth/road_profile.csv.
#include <string>
#include <vector>

#include "scenes/World.hpp"

namespace scanbench {

/// Writes the truth files into `dir` (created), each atomically. `observed_frames`, if given,
/// holds per defect the number of frames in which a camera saw it.
void writeWorldTruth(const World& world, const std::string& dir,
                     const std::vector<int>* observed_frames = nullptr);

}  // namespace scanbench
