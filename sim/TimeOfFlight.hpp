#pragma once
/// Continuous-wave time of flight as the Kinect v2 measures it: the returns a pixel sees add up
/// as phasors at each of its three modulation frequencies (16, 80, 120 MHz), and the depth is
/// decoded from the three wrapped phases by phase unwrapping (the principle libfreenect2
/// documents for the device: wrap counts chosen so the three agree, then their weighted mean).
#include <array>
#include <cmath>
#include <complex>

namespace scanbench {

constexpr double kSpeedOfLight = 299792458.0;
/// Modulation frequencies (Hz), in the order the device captures them.
constexpr std::array<double, 3> kKinectFrequencies = {80e6, 16e6, 120e6};

/// One frequency's half wavelength: the range over which its phase wraps (m).
inline double wrapRange(double frequency_hz) { return kSpeedOfLight / (2 * frequency_hz); }

/// Phase (rad, unwrapped) of a return at `range_m` at one modulation frequency.
inline double tofPhase(double range_m, double frequency_hz) { return 2 * M_PI * range_m / wrapRange(frequency_hz); }

/// The phasor of one return of amplitude `amplitude` at range `range_m`, at each frequency.
std::array<std::complex<double>, 3> tofPhasors(double range_m, double amplitude);

struct TofDecoded {
  double range_m = 0.0;      ///< along the ray; 0 when the unwrapping has no confident answer
  double residual_m = 0.0;   ///< weighted rms disagreement of the three unwrapped ranges
  bool valid = false;
};

/// Decodes wrapped phases (rad, any branch) into a range over the unambiguous interval of the
/// three frequencies (c / (2 x 8 MHz) = 18.7 m). Each frequency's range is weighted by f^2 (its
/// precision for equal phase noise). `max_residual_m` rejects answers whose unwrapped ranges
/// disagree by more (phase noise or mixed returns too large for a confident wrap count).
TofDecoded decodeTofPhases(const std::array<double, 3>& phases_rad, double max_residual_m);

/// The decode of three phases whose unwrapped ranges are known (`ranges_m`, one per frequency:
/// a single return's range, moved and noisy, as each capture saw it): when all lie in
/// [0, 9 m] within 10 cm of one another, no other choice of wrap counts comes within 15 cm of
/// agreeing, so decodeTofPhases would answer their weighted mean; that answer (to rounding) is
/// written to `out` without the search. False, and `out` untouched, otherwise.
bool decodeTofRanges(const std::array<double, 3>& ranges_m, double max_residual_m, TofDecoded& out);

/// The decode's weights: each frequency's f^2 and one over their sum, as decodeTofRanges uses
/// them (for a batched decode that must give its answers to the bit).
struct TofRangeWeights {
  std::array<double, 3> weight;
  double inv_weight_sum;
};
const TofRangeWeights& tofRangeWeights();

}  // namespace scanbench
